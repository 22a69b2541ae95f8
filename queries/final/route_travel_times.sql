-- route_travel_times: mean travel time per route group x vehicle class x ACC/CACC x equipped
--   share, on any SUMO scenario (Table 6 in long form)
-- inputs: run_arms (simulator = 'sumo': queries/intermediate/run_arms.sql), route_run_means
--   (queries/intermediate/route_run_means.sql)
-- grain: one row per scenario x car-following model x context x equipped share x route group x
--   class; context_id as in travel_times.sql
-- units: seconds; share in percent; runs; vehicles per run (arrived, of the group and class)
-- outputs: scenario, model, context_id, share_pct (%), route (route group: A, B, an O-D
--   'from>to' or 'all', see route_trips.sql), class (ordinary, equipped, all, vclass:...,
--   vtype:...), acc_s (s), cacc_s (s), acc_delay_s (s), cacc_delay_s (s), n_runs_acc,
--   n_runs_cacc, vehicles_per_run (veh)
-- notes: the cells of travel_times.sql (the paper's layout, routes A and B) for every route
--   group and class: per run the mean over the group's arrived vehicles of the class, then
--   the mean over runs (seeds), rounded to 0.1 s. A share-0 run fills both the ACC and the
--   CACC columns; CACC runs count only with platoon links getvariable('platoon_links')
--   (default 'base'; an explicit edge list counts as 'base'). The grouping (labelled routes,
--   O-D or all vehicles) is route_trips.sql's tunable trip_grouping.
-- tunables: platoon_links ('base')
with
columns_ as (
    select a.*, k.kind_col
    from run_arms as a
    cross join (values ('acc'), ('cacc')) as k (kind_col)
    where
        a.simulator = 'sumo'
        and (a.share_pct = 0 or a.kind = k.kind_col)
        and (
            k.kind_col = 'acc'
            or a.share_pct = 0
            or a.links = coalesce(getvariable('platoon_links'), 'base')
        )
),

per_run as (
    select
        r.scenario,
        r.model,
        r.context_id,
        r.share_pct,
        r.kind_col,
        r.run_id,
        m.route,
        m.class,
        m.travel_s,
        m.delay_s,
        m.n_vehicles
    from route_run_means as m
    inner join columns_ as r on m.run_id = r.run_id
),

final as (
    select
        scenario,
        model,
        context_id,
        share_pct,
        route,
        class,
        round(avg(travel_s) filter (where kind_col = 'acc'), 1) as acc_s,
        round(avg(travel_s) filter (where kind_col = 'cacc'), 1) as cacc_s,
        round(avg(delay_s) filter (where kind_col = 'acc'), 1) as acc_delay_s,
        round(avg(delay_s) filter (where kind_col = 'cacc'), 1) as cacc_delay_s,
        count(distinct run_id) filter (where kind_col = 'acc') as n_runs_acc,
        count(distinct run_id) filter (where kind_col = 'cacc') as n_runs_cacc,
        round(avg(n_vehicles), 1) as vehicles_per_run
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
    case class when 'ordinary' then 0 when 'equipped' then 1 when 'all' then 2 else 3 end,
    class
