-- viewer_micro_steps: the trajectories of one micro run, for the recording
-- inputs: steps
-- grain: one row per (veh_id, t) of the run
-- units: t s, x m, v m/s, a m/s^2
-- outputs: veh_id, t (s), x (m), v (m/s), a (m/s^2), vtype
-- notes: variable run_id.
with
final as (
    select veh_id, t, x, v, a, cast(vtype as varchar) as vtype
    from steps
    where run_id = cast(getvariable('run_id') as varchar)
)

select * from final
order by veh_id, t
