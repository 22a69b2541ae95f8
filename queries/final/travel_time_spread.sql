-- travel_time_spread: the seed-to-seed spread behind every cell of the travel-time tables (SUMO)
-- inputs: run_arms (case, share, links: queries/intermediate/run_arms.sql), route_run_means
--   (per-run means by route group and class: queries/intermediate/route_run_means.sql)
-- grain: one row per case (runs.case_id: one configuration over its seeds), route group and
--   class
-- units: seconds; share in percent
-- outputs: scenario, model, case_id, kind, share_pct (%), links (platoon links: base, extra or
--   none, run_arms.sql), platoon_edges (the explicit edge list standing for base, else null),
--   route (route group, see route_trips.sql), class (ordinary, equipped, all, vclass:...,
--   vtype:...), n_runs (seeds), mean_s (s, mean of the run means), sd_s (s, sample SD of the
--   run means, null for one run), min_s (s), max_s (s), mean_delay_s (s, insertion delay),
--   seeds (list)
-- notes: the cells of travel_times.sql and route_travel_times.sql are means over runs; this
--   says how far apart the runs are. With sigma 0 all spread comes from which vehicles are
--   equipped and from the demand draw of each seed (pipeline/errata.md: SD up to about 220 s
--   on the authors' network). Run means are over the arrived vehicles
--   of the group and class, the same vehicles for travel time and insertion delay
--   (route_run_means.sql).
with
per_run as (
    select m.*, a.scenario, a.model, a.case_id, a.kind, a.share_pct, a.links, a.platoon_edges,
        a.seed
    from route_run_means as m
    inner join run_arms as a using (run_id)
    where a.simulator = 'sumo'
),

final as (
    select
        scenario,
        model,
        case_id,
        kind,
        share_pct,
        links,
        platoon_edges,
        route,
        class,
        count(*) as n_runs,
        avg(travel_s) as mean_s,
        stddev_samp(travel_s) as sd_s,
        min(travel_s) as min_s,
        max(travel_s) as max_s,
        avg(delay_s) as mean_delay_s,
        string_agg(cast(seed as varchar), ',' order by seed) as seeds
    from per_run
    group by all
)

select * from final
order by scenario, model, kind, share_pct, links, case_id, route,
    list_position(['ordinary', 'equipped', 'all'], class), class
