-- trajectory_steps: position, speed and acceleration of the first vehicles of one run
-- inputs: steps
-- grain: one row per (veh_id, t) of the run's vehicles veh_id < first_vehicles
-- units: t s, x m, v m/s, a m/s^2
-- outputs: veh_id, t (s), x (m), v (m/s), a (m/s^2)
-- notes: variables run_id, first_vehicles (veh_id 0 is the head of the queue).
with
final as (
    select cast(veh_id as integer) as veh_id, t, x, v, a
    from steps
    where
        run_id = cast(getvariable('run_id') as varchar)
        and cast(veh_id as integer) < cast(getvariable('first_vehicles') as integer)
)

select * from final
order by veh_id, t
