-- detector_crossings: headways.sql rows of some runs at one detector, with the acceleration at
--   each crossing
-- inputs: headways (queries/final/headways.sql), steps (a)
-- grain: one row per crossing (run_id, position)
-- units: t s, headway_s s, flow_vph veh/h, v m/s, gap m, a m/s^2
-- outputs: run_id, position, veh_id, vtype, t (s), headway_s (s), flow_vph (veh/h), v (m/s),
--   gap (m), in_window, a (m/s^2, null for a run stored without a steps log)
-- notes: variables run_ids (list), detector. The acceleration at a crossing is the vehicle's
--   at the last recorded step at or before the crossing time (an ASOF join on steps).
with
sel as (
    select h.*
    from headways as h
    where
        list_contains(cast(getvariable('run_ids') as varchar[]), h.run_id)
        and h.detector = cast(getvariable('detector') as varchar)
),

s as (
    select run_id, veh_id, t, a
    from steps
    where list_contains(cast(getvariable('run_ids') as varchar[]), run_id)
),

final as (
    select
        sel.run_id,
        sel.position,
        sel.veh_id,
        sel.vtype,
        sel.t,
        sel.headway_s,
        sel.flow_vph,
        sel.v,
        sel.gap,
        sel.in_window,
        s.a
    from sel
    asof left join s
        on sel.run_id = s.run_id and sel.veh_id = s.veh_id and s.t <= sel.t + 1e-9
)

select * from final
order by run_id, position
