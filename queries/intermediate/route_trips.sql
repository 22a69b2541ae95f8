-- route_trips: arrived vehicles of routes A and B, once in their class and once in 'all'
-- inputs: vehicle_trips (the view of queries/intermediate/vehicle_trips.sql)
-- grain: two rows per arrived vehicle on route A or B: (run_id, veh_id, class) with class its
--   own ('ordinary' or 'equipped') and 'all'
-- units: s
-- outputs: run_id, veh_id, route (A or B), class (ordinary, equipped, all), travel_s (s),
--   delay_s (s)
-- notes: the one classing rule of the paper's Tables 6 and 7 (travel_times.sql,
--   platoon_links.sql): every vehicle type but 'ordinary' is equipped (acc, cacc); vehicles
--   that have not arrived are left out.
with
trips as (
    select
        run_id,
        veh_id,
        route,
        case when vtype = 'ordinary' then 'ordinary' else 'equipped' end as class,
        travel_s,
        delay_s
    from vehicle_trips
    where route in ('A', 'B') and arrive_t is not null
),

final as (
    select run_id, veh_id, route, class, travel_s, delay_s from trips
    union all
    select run_id, veh_id, route, 'all' as class, travel_s, delay_s from trips
)

select * from final
order by run_id, veh_id, class
