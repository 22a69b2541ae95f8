-- viewer_sumo_steps: the vehicles of one SUMO run on their lanes, for the recording
-- inputs: steps
-- grain: one row per (veh_id, t) of the run
-- units: t s, odometer_m m
-- outputs: t (s), veh_id, edge, lane, odometer_m (m), vtype, platoon_role
-- notes: variable run_id.
with
final as (
    select
        t,
        cast(veh_id as varchar) as veh_id,
        cast(edge as varchar) as edge,
        cast(lane as varchar) as lane,
        odometer_m,
        cast(vtype as varchar) as vtype,
        cast(platoon_role as varchar) as platoon_role
    from steps
    where run_id = cast(getvariable('run_id') as varchar)
)

select * from final
order by veh_id, t
