-- safety: safety surrogates per run and vehicle type (time gap, TTC, deceleration, jerk)
-- inputs: safety_steps (the view of queries/intermediate/safety_steps.sql), runs
-- grain: one row per (run_id, vtype); vtype 'all' pools every vehicle of the run
-- units: s, m, m/s2, m/s3, share in [0, 1]
-- outputs: run_id, case_id, simulator, experiment, model, a_max (m/s2), kind, share,
--   replicate, vtype, n_vehicles, time_with_leader_s (s), min_gap_m (m), min_time_gap_s (s),
--   min_ttc_s (s), share_ttc_below (time share with TTC < ttc_threshold_s),
--   share_time_gap_below (time share with time gap < time_gap_threshold_s),
--   max_decel_m_per_s2 (m/s2, >= 0), max_abs_jerk_m_per_s3 (m/s3)
-- notes: see docs/analytics.md.
--   time gap = gap / v (moving vehicles only); TTC = gap /
--   (v - v_leader) while closing in (v > v_leader), else none; the leader's speed comes from its
--   own steps row at the same t; a gap with no leader_id is a fixed obstacle (v_leader = 0,
--   e.g. the blocking vehicle at the red light). Shares are time-weighted: a steps row stands
--   for the interval to its vehicle's next row (the last row repeats the previous interval),
--   over the time the vehicle has a leader or obstacle. Deceleration = -a; jerk = forward
--   difference (a_next - a) / (t_next - t) of consecutive rows of a vehicle.
-- tunables: ttc_threshold_s (1.5), time_gap_threshold_s (1.0)
with
flagged as (
    -- every steps row with its surrogates: queries/intermediate/safety_steps.sql
    select * from safety_steps
),

by_type as (
    select
        run_id,
        case when grouping(vtype) = 1 then 'all' else vtype end as vtype,
        count(distinct veh_id) as n_vehicles,
        sum(dt_s) filter (where has_leader) as time_with_leader_s,
        min(gap) as min_gap_m,
        min(time_gap_s) as min_time_gap_s,
        min(ttc_s) as min_ttc_s,
        coalesce(sum(dt_s) filter (where ttc_below), 0)
        / nullif(sum(dt_s) filter (where has_leader), 0) as share_ttc_below,
        coalesce(sum(dt_s) filter (where time_gap_below), 0)
        / nullif(sum(dt_s) filter (where has_leader), 0) as share_time_gap_below,
        greatest(0.0, -min(a)) as max_decel_m_per_s2,
        max(abs(jerk_m_per_s3)) as max_abs_jerk_m_per_s3
    from flagged
    group by grouping sets ((run_id, vtype), (run_id))
),

final as (
    select
        b.run_id,
        r.case_id,
        r.simulator,
        r.experiment,
        r.model,
        r.a_max,
        r.kind,
        r.share,
        r.replicate,
        b.vtype,
        b.n_vehicles,
        b.time_with_leader_s,
        b.min_gap_m,
        b.min_time_gap_s,
        b.min_ttc_s,
        b.share_ttc_below,
        b.share_time_gap_below,
        b.max_decel_m_per_s2,
        b.max_abs_jerk_m_per_s3
    from by_type as b
    inner join runs as r on b.run_id = r.run_id
)

select * from final
order by run_id, vtype
