-- run_travel_times: mean travel time and insertion delay per run, route and vehicle type
-- inputs: vehicle_trips (queries/intermediate/vehicle_trips.sql: the one parser of depart
--   and arrive events), runs
-- grain: one row per (run_id, route, vtype); 'all' in route and/or vtype pools that column
-- units: seconds, vehicles
-- outputs: run_id, simulator, scenario, model, kind, share, replicate, route, vtype,
--   n_departed, n_arrived, mean_travel_time_s (s, arrive t - depart t over arrived
--   vehicles), mean_insertion_delay_s (s, depart t - scheduled_s)
-- notes: the per-run input of compare (travel_times.sql is the paper's Table 6 layout, one
--   row per share and class over runs). Vehicles that have not arrived count in n_departed
--   only. Route, vtype, first depart and first arrive: the rules of vehicle_trips.sql.
with
trips as (
    -- every departed vehicle, parsed once: queries/intermediate/vehicle_trips.sql
    select run_id, route, vtype, travel_s as travel_time_s, delay_s as insertion_delay_s
    from vehicle_trips
),

grouped as (
    select
        run_id,
        case when grouping(route) = 1 then 'all' else route end as route,
        case when grouping(vtype) = 1 then 'all' else vtype end as vtype,
        count(*) as n_departed,
        count(travel_time_s) as n_arrived,
        avg(travel_time_s) as mean_travel_time_s,
        avg(insertion_delay_s) as mean_insertion_delay_s
    from trips
    group by grouping sets ((run_id, route, vtype), (run_id, route), (run_id, vtype), (run_id))
),

final as (
    select
        g.run_id,
        r.simulator,
        r.scenario,
        r.model,
        r.kind,
        r.share,
        r.replicate,
        g.route,
        g.vtype,
        g.n_departed,
        g.n_arrived,
        g.mean_travel_time_s,
        g.mean_insertion_delay_s
    from grouped as g
    inner join runs as r on g.run_id = r.run_id
)

select * from final
order by run_id, route, vtype
