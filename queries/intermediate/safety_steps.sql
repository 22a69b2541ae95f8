-- safety_steps: the safety surrogates of every steps row (time gap, TTC, jerk, flags)
-- inputs: steps (v, a, gap, leader_id), runs (dt_s)
-- grain: one row per steps row (run_id, veh_id, t)
-- units: s, m, m/s, m/s2, m/s3
-- outputs: run_id, veh_id (text), vtype, t (s), v (m/s), a (m/s2), gap (m), leader_id,
--   leader_v (m/s), dt_s (s, the interval the row stands for), jerk_m_per_s3 (m/s3),
--   time_gap_s (s), closing_speed_m_per_s (m/s), ttc_s (s), has_leader, ttc_below,
--   time_gap_below
-- notes: see docs/analytics.md. The per-row input of safety_vehicles, safety and braking.
--   time gap = gap / v (moving vehicles only); TTC = gap / (v - v_leader) while closing in
--   (v > v_leader), else none; the leader's speed comes from its own steps row at the same t;
--   a gap with no leader_id is a fixed obstacle (v_leader = 0, e.g. the blocking vehicle at
--   the red light). A steps row stands for the interval to its vehicle's next row (the last
--   row repeats the previous interval). Jerk = forward difference (a_next - a) / (t_next - t).
-- tunables: ttc_threshold_s (1.5), time_gap_threshold_s (1.0)
with
params as (
    select
        cast(coalesce(getvariable('ttc_threshold_s'), 1.5) as double) as ttc_threshold_s,
        cast(coalesce(getvariable('time_gap_threshold_s'), 1.0) as double)
            as time_gap_threshold_s
),

with_leader as (
    select
        s.run_id,
        cast(s.veh_id as varchar) as veh_id,
        cast(s.vtype as varchar) as vtype,
        s.t,
        s.v,
        s.a,
        s.gap,
        s.leader_id,
        l.v as leader_v
    from steps as s
    left join steps as l
        on s.run_id = l.run_id and s.t = l.t and s.leader_id = l.veh_id
),

intervals as (
    select
        w.*,
        coalesce(
            lead(w.t) over v_t - w.t, w.t - lag(w.t) over v_t, r.dt_s
        ) as dt_s,
        (lead(w.a) over v_t - w.a) / (lead(w.t) over v_t - w.t) as jerk_m_per_s3
    from with_leader as w
    inner join runs as r on w.run_id = r.run_id
    window v_t as (partition by w.run_id, w.veh_id order by w.t)
),

surrogates as (
    select
        i.*,
        case when i.gap is not null and i.v > 0 then i.gap / i.v end as time_gap_s,
        i.v - coalesce(i.leader_v, case when i.leader_id is null then 0.0 end)
            as closing_speed_m_per_s
    from intervals as i
),

flagged as (
    select
        s.*,
        case
            when s.gap is not null and s.closing_speed_m_per_s > 0
                then s.gap / s.closing_speed_m_per_s
        end as ttc_s,
        s.gap is not null as has_leader,
        coalesce(s.gap is not null and s.closing_speed_m_per_s > 0
            and s.gap / s.closing_speed_m_per_s < p.ttc_threshold_s, false) as ttc_below,
        coalesce(s.gap is not null and s.v > 0
            and s.gap / s.v < p.time_gap_threshold_s, false) as time_gap_below
    from surrogates as s
    cross join params as p
),

final as (
    select * from flagged
)

select * from final
order by run_id, veh_id, t
