-- sumo_run_summary: travel times per route and vehicle type of SUMO runs, with the
--   teleports and collisions of each row's vehicles (acclab run sumo)
-- inputs: run_travel_times (queries/intermediate/run_travel_times.sql), vehicle_trips (the
--   route and vtype of each vehicle), events (kind 'teleport', 'collision')
-- grain: one row per (run_id, route, vtype) of run_travel_times with route A, B or all
-- units: s; vehicles; events
-- outputs: run_id, route, vtype, n_departed, n_arrived, mean_travel_time_s (s),
--   mean_insertion_delay_s (s), teleports, collisions
-- notes: teleports and collisions count the events of the row's vehicles (its route and
--   vtype, 'all' pooling either); a collision counts for its collider.
with
final as (
    select
        t.run_id,
        t.route,
        t.vtype,
        t.n_departed,
        t.n_arrived,
        t.mean_travel_time_s,
        t.mean_insertion_delay_s,
        (
            select count(*)
            from events as e
            inner join vehicle_trips as v on v.run_id = e.run_id and v.veh_id = e.veh_id
            where
                e.run_id = t.run_id and e.kind = 'teleport'
                and t.route in ('all', v.route) and t.vtype in ('all', v.vtype)
        ) as teleports,
        (
            select count(*)
            from events as e
            inner join vehicle_trips as v on v.run_id = e.run_id and v.veh_id = e.veh_id
            where
                e.run_id = t.run_id and e.kind = 'collision'
                and t.route in ('all', v.route) and t.vtype in ('all', v.vtype)
        ) as collisions
    from run_travel_times as t
    where t.route in ('A', 'B', 'all')
)

select * from final
order by run_id, route, vtype
