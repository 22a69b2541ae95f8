-- travel_times: mean travel time per route (A, B) x vehicle class x ACC/CACC x equipped share,
--   laid out as the paper's Table 6
-- inputs: runs (simulator = 'sumo'), route_trips (the view of
--   queries/intermediate/route_trips.sql)
-- grain: one row per scenario x car-following model x context x equipped share x vehicle class
--   (ordinary, equipped, all); the context (context_id) is the configuration less the table's
--   axes (seed, share, kind, platoon_links): runs of other durations, demand or vehicle
--   parameters form rows of their own and are never averaged into a cell
-- units: seconds; share in percent; runs; vehicles per run (arrived, of the class)
-- outputs: scenario, model, context_id, share_pct (%), class, a_acc_s (s), a_cacc_s (s), b_acc_s
--   (s), b_cacc_s (s), a_acc_delay_s (s), a_cacc_delay_s (s), b_acc_delay_s (s), b_cacc_delay_s
--   (s), n_runs_acc, n_runs_cacc, vehicles_per_run_a (veh), vehicles_per_run_b (veh)
-- Travel time is arrive t minus depart t (insertion into the network), as SUMO's tripinfo duration;
-- the wait to enter the network (insertion t minus the scheduled depart) is shown separately in the
-- *_delay_s columns. Per run the mean over the route's arrived vehicles of the class, then the mean
-- over runs (seeds). Vehicles that never arrive are left out (count them with the events table).
-- A share-0 run has no equipped vehicle, so it fills both the ACC and the CACC columns.
-- CACC runs count only with platoon links getvariable('platoon_links') (default 'base'); an
-- explicit edge list (a user's, or the automatic choice of the most saturated approaches)
-- stands in the 'base' column: it is the study's one set of platoon links.
with sumo_runs as (
    select
        run_id,
        scenario,
        model,
        config_context(config_json, ['seed', 'share', 'kind', 'platoon_links']) as context_id,
        kind,
        cast(round(share * 100) as integer) as share_pct,
        case
            when json_extract_string(config_json, '$.platoon_links') in ('extra', 'none')
                then json_extract_string(config_json, '$.platoon_links')
            else 'base'
        end as links
    from runs
    where simulator = 'sumo'
),

classed as (
    -- arrived A/B vehicles in their class and in 'all': queries/intermediate/route_trips.sql
    select run_id, route, class, travel_s, delay_s
    from route_trips
),

columns_ as (
    select r.*, k.kind_col
    from sumo_runs as r
    cross join (values ('acc'), ('cacc')) as k (kind_col)
    where
        (r.share_pct = 0 or r.kind = k.kind_col)
        and (
            k.kind_col = 'acc'
            or r.share_pct = 0
            or r.links = coalesce(getvariable('platoon_links'), 'base')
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
        c.route,
        c.class,
        avg(c.travel_s) as travel_s,
        avg(c.delay_s) as delay_s,
        count(*) as n_vehicles
    from classed as c
    inner join columns_ as r on r.run_id = c.run_id
    group by all
),

final as (
    select
        scenario,
        model,
        context_id,
        share_pct,
        class,
        round(avg(travel_s) filter (where route = 'A' and kind_col = 'acc'), 1) as a_acc_s,
        round(avg(travel_s) filter (where route = 'A' and kind_col = 'cacc'), 1) as a_cacc_s,
        round(avg(travel_s) filter (where route = 'B' and kind_col = 'acc'), 1) as b_acc_s,
        round(avg(travel_s) filter (where route = 'B' and kind_col = 'cacc'), 1) as b_cacc_s,
        round(avg(delay_s) filter (where route = 'A' and kind_col = 'acc'), 1) as a_acc_delay_s,
        round(avg(delay_s) filter (where route = 'A' and kind_col = 'cacc'), 1) as a_cacc_delay_s,
        round(avg(delay_s) filter (where route = 'B' and kind_col = 'acc'), 1) as b_acc_delay_s,
        round(avg(delay_s) filter (where route = 'B' and kind_col = 'cacc'), 1) as b_cacc_delay_s,
        count(distinct run_id) filter (where kind_col = 'acc') as n_runs_acc,
        count(distinct run_id) filter (where kind_col = 'cacc') as n_runs_cacc,
        round(avg(n_vehicles) filter (where route = 'A'), 1) as vehicles_per_run_a,
        round(avg(n_vehicles) filter (where route = 'B'), 1) as vehicles_per_run_b
    from per_run
    group by scenario, model, context_id, share_pct, class
)

select * from final
order by
    scenario,
    model,
    context_id,
    share_pct,
    case class when 'ordinary' then 0 when 'equipped' then 1 else 2 end
