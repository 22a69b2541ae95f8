-- macro_contour_cells: flow and speed per link and time of some macro runs
-- inputs: macro_contours (queries/final/macro_contours.sql)
-- grain: one row per (run, link, t)
-- units: t s, x_m m, flow_vph veh/h, speed_mps m/s
-- outputs: a_max (m/s^2), run_id, t (s), x_m (m), flow_vph (veh/h), speed_mps (m/s, null where
--   a link is empty)
-- notes: variable run_ids (list).
with
final as (
    select c.a_max, c.run_id, c.t, c.x_m, c.flow_vph, c.speed_mps
    from macro_contours as c
    where list_contains(cast(getvariable('run_ids') as varchar[]), c.run_id)
)

select * from final
order by a_max, x_m, t
