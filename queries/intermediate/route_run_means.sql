-- route_run_means: mean travel time and insertion delay per run, route group and class
-- inputs: route_trips (the view of queries/intermediate/route_trips.sql)
-- grain: one row per (run_id, route, class) with at least one arrived vehicle
-- units: s; vehicles
-- outputs: run_id, route (the route group of route_trips.sql), class (as route_trips.sql),
--   n_vehicles (veh, arrived vehicles of the group and class), travel_s (s, their mean
--   travel time), delay_s (s, their mean insertion delay)
-- notes: the per-run means every travel-time table is built on: a cell of travel_times,
--   platoon_links, route_travel_times, route_platoon_links and travel_time_spread is a mean
--   or spread of these over the runs (seeds) of one arm, and paired_travel_times pairs them
--   by seed. Both means are over the same vehicles, the arrived ones (vehicles that never
--   arrive have no travel time; count them with run_travel_times' n_departed).
with
final as (
    select
        run_id,
        route,
        class,
        count(*) as n_vehicles,
        avg(travel_s) as travel_s,
        avg(delay_s) as delay_s
    from route_trips
    group by run_id, route, class
)

select * from final
order by run_id, route, class
