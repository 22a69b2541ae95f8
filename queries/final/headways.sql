-- headways: time headway and flow of every detector crossing.
-- inputs: events (kind = 'detector'), run_windows (the counting window:
--   queries/intermediate/run_windows.sql)
-- grain: one row per crossing (run_id, detector, position)
-- units: t s, headway_s s, flow_vph veh/h, v m/s, gap m
-- outputs: run_id, detector, position (1 = first vehicle across after green), veh_id, vtype,
--   leader_vtype (type of the vehicle that crossed just before; null for the first), t (s),
--   headway_s (s, time since the previous crossing; null for the first), flow_vph (veh/h,
--   3600 / headway_s), v (m/s), gap (m, front-to-tail, at the crossing), in_window (bool)
with crossings as (
    select run_id, source as detector, veh_id, vtype, t, v, gap
    from events
    where kind = 'detector'
),

windows as (
    select run_id, window_start_s, window_s from run_windows
),

ordered as (
    select
        *,
        row_number() over w as position,
        lag(vtype) over w as leader_vtype,
        t - lag(t) over w as headway_s
    from crossings
    window w as (partition by run_id, detector order by t, veh_id)
),

final as (
    select
        o.run_id,
        o.detector,
        o.position,
        o.veh_id,
        o.vtype,
        o.leader_vtype,
        o.t,
        o.headway_s,
        case when o.headway_s > 0 then 3600.0 / o.headway_s end as flow_vph,
        o.v,
        o.gap,
        (o.t >= w.window_start_s and o.t < w.window_start_s + w.window_s) as in_window
    from ordered as o
    inner join windows as w using (run_id)
)

select * from final
order by run_id, detector, position
