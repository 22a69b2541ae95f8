-- route_platoon_links: mean travel time with platooning on the base ("P") versus the extra
--   ("(P)") links per route group and class, on any SUMO scenario (Table 7 in long form)
-- inputs: run_arms (CACC runs at a share > 0: queries/intermediate/run_arms.sql),
--   route_run_means (queries/intermediate/route_run_means.sql)
-- grain: one row per scenario x car-following model x context x CACC share x route group x
--   class (ordinary, cacc, all, vclass:..., vtype:...); context_id as in travel_times.sql
-- units: seconds; share in percent; counts in runs
-- outputs: scenario, model, context_id, share_pct (%), route (route group, see
--   route_trips.sql), class, base_s (s), extra_s (s), base_delay_s (s), extra_delay_s (s),
--   n_runs_base, n_runs_extra
-- notes: travel time and insertion delay as in route_travel_times.sql; per run the mean over
--   arrived vehicles, then the mean over runs (seeds), rounded to 0.1 s. The equipped class is
--   named 'cacc' here (every equipped vehicle of these runs is CACC). Runs whose platoon
--   links are an explicit edge list stand in the base column (run_arms.sql: the study's one
--   set of platoon links); CACC runs without platoon links are left out.
with
cacc_runs as (
    select *
    from run_arms
    where simulator = 'sumo' and arm in ('cacc_base', 'cacc_extra')
),

per_run as (
    select
        r.scenario,
        r.model,
        r.context_id,
        r.share_pct,
        r.links,
        r.run_id,
        m.route,
        case when m.class = 'equipped' then 'cacc' else m.class end as class,
        m.travel_s,
        m.delay_s
    from route_run_means as m
    inner join cacc_runs as r on m.run_id = r.run_id
),

final as (
    select
        scenario,
        model,
        context_id,
        share_pct,
        route,
        class,
        round(avg(travel_s) filter (where links = 'base'), 1) as base_s,
        round(avg(travel_s) filter (where links = 'extra'), 1) as extra_s,
        round(avg(delay_s) filter (where links = 'base'), 1) as base_delay_s,
        round(avg(delay_s) filter (where links = 'extra'), 1) as extra_delay_s,
        count(distinct run_id) filter (where links = 'base') as n_runs_base,
        count(distinct run_id) filter (where links = 'extra') as n_runs_extra
    from per_run
    group by scenario, model, context_id, share_pct, route, class
)

select * from final
order by
    scenario,
    model,
    context_id,
    share_pct,
    route,
    case class when 'ordinary' then 0 when 'cacc' then 1 when 'all' then 2 else 3 end,
    class
