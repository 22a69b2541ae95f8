-- travel_time_spread: the seed-to-seed spread behind every cell of Tables 6 and 7 (SUMO).
-- inputs: run_travel_times (queries/intermediate/run_travel_times.sql), runs (config_json
--   $.platoon_links, $.seed)
-- grain: one row per case (runs.case_id: one configuration over its seeds), route and class
-- units: seconds; share in percent
-- outputs: scenario, model, case_id, kind, share_pct (%), links (platoon links: base, extra, none
--   or
--   the edge list), route (A, B), class (ordinary, equipped, all), n_runs (seeds),
--   mean_s (s, mean of the run means), sd_s (s, sample SD of the run means, null for one
--   run), min_s (s), max_s (s), mean_delay_s (s, insertion delay), seeds (list)
-- notes: the cells of travel_times.sql are means over runs; this says how far apart the
--   runs are. With sigma 0 all spread comes from which vehicles are equipped and from the
--   demand draw of each seed (pipeline/errata.md: SD up to about 220 s on the authors' network).
with per_run as (
    select
        t.*,
        r.seed,
        r.case_id,
        coalesce(json_extract_string(r.config_json, '$.platoon_links'), 'none') as links
    from run_travel_times as t
    inner join runs as r using (run_id)
    where t.simulator = 'sumo' and t.route in ('A', 'B')
),

classed as (
    select
        *,
        case
            when vtype = 'all' then 'all'
            when vtype = 'ordinary' then 'ordinary'
            else 'equipped'
        end as class
    from per_run
    where vtype = 'all' or vtype = 'ordinary' or vtype = kind
),

final as (
    select
        scenario,
        model,
        case_id,
        kind,
        cast(round(share * 100) as integer) as share_pct,
        links,
        route,
        class,
        count(*) as n_runs,
        avg(mean_travel_time_s) as mean_s,
        stddev_samp(mean_travel_time_s) as sd_s,
        min(mean_travel_time_s) as min_s,
        max(mean_travel_time_s) as max_s,
        avg(mean_insertion_delay_s) as mean_delay_s,
        string_agg(cast(seed as varchar), ',' order by seed) as seeds
    from classed
    group by all
)

select * from final
order by scenario, model, kind, share_pct, links, case_id, route,
    list_position(['ordinary', 'equipped', 'all'], class)
