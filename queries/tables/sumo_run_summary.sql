-- sumo_run_summary: travel times per route and vehicle type of SUMO runs, with their
--   teleports and collisions (acclab run sumo)
-- inputs: run_travel_times (queries/intermediate/run_travel_times.sql), events (kind
--   'teleport', 'collision')
-- grain: one row per (run_id, route, vtype) of run_travel_times with route A, B or all
-- units: s; vehicles; events
-- outputs: run_id, route, vtype, n_departed, n_arrived, mean_travel_time_s (s),
--   mean_insertion_delay_s (s), teleports, collisions
-- notes: teleports and collisions are the run's totals (every row of a run repeats them).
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
            select count(*) from events as e
            where e.run_id = t.run_id and e.kind = 'teleport'
        ) as teleports,
        (
            select count(*) from events as e
            where e.run_id = t.run_id and e.kind = 'collision'
        ) as collisions
    from run_travel_times as t
    where t.route in ('A', 'B', 'all')
)

select * from final
order by run_id, route, vtype
