-- braking: maximum deceleration and jerk per model and experiment (Helly's "unacceptable" braking)
-- inputs: safety_steps (the view of queries/intermediate/safety_steps.sql), runs
-- grain: one row per (simulator, experiment, model, a_max, kind, share, vtype); vtype 'all'
--   pools every vehicle type
-- units: m/s2, m/s3, s
-- outputs: simulator, experiment, model, a_max (m/s2), kind, share, vtype, n_runs,
--   n_vehicles, max_decel_m_per_s2 (m/s2, >= 0), max_decel_run_id, max_decel_veh_id,
--   max_decel_t_s (s) (where the maximum deceleration happened; null without braking),
--   max_abs_jerk_m_per_s3 (m/s3), p99_abs_jerk_m_per_s3 (m/s3, over rows),
--   time_decel_above_b_s (s, summed over vehicles, deceleration > braking_comfort_m_per_s2)
-- notes: see docs/analytics.md.
--   time gap = gap / v (moving vehicles only); TTC = gap /
--   (v - v_leader) while closing in (v > v_leader), else none; the leader's speed comes from its
--   own steps row at the same t; a gap with no leader_id is a fixed obstacle (v_leader = 0,
--   e.g. the blocking vehicle at the red light). Shares are time-weighted: a steps row stands
--   for the interval to its vehicle's next row (the last row repeats the previous interval),
--   over the time the vehicle has a leader or obstacle. Deceleration = -a; jerk = forward
--   difference (a_next - a) / (t_next - t) of consecutive rows of a vehicle.
-- tunables: braking_comfort_m_per_s2 (2.0, the paper's b); ttc_threshold_s and
--   time_gap_threshold_s are read by the shared CTEs but do not change this table
with
flagged as (
    -- every steps row with its surrogates: queries/intermediate/safety_steps.sql
    select * from safety_steps
),

braking_params as (
    select cast(coalesce(getvariable('braking_comfort_m_per_s2'), 2.0) as double)
        as comfort_m_per_s2
),

described as (
    select
        f.*,
        r.simulator,
        r.experiment,
        r.model,
        r.a_max,
        r.kind,
        r.share
    from flagged as f
    inner join runs as r on f.run_id = r.run_id
),

by_model as (
    select
        simulator,
        experiment,
        model,
        a_max,
        kind,
        share,
        case when grouping(vtype) = 1 then 'all' else vtype end as vtype,
        count(distinct run_id) as n_runs,
        count(distinct (run_id, veh_id)) as n_vehicles,
        greatest(0.0, -min(a)) as max_decel_m_per_s2,
        case when min(a) < 0 then arg_min(run_id, a) end as max_decel_run_id,
        case when min(a) < 0 then arg_min(veh_id, a) end as max_decel_veh_id,
        case when min(a) < 0 then arg_min(t, a) end as max_decel_t_s,
        max(abs(jerk_m_per_s3)) as max_abs_jerk_m_per_s3,
        quantile_cont(abs(jerk_m_per_s3), 0.99) as p99_abs_jerk_m_per_s3,
        coalesce(sum(d.dt_s) filter (where -d.a > b.comfort_m_per_s2), 0)
            as time_decel_above_b_s
    from described as d
    cross join braking_params as b
    group by grouping sets (
        (simulator, experiment, model, a_max, kind, share, vtype),
        (simulator, experiment, model, a_max, kind, share)
    )
),

final as (
    select * from by_model
)

select * from final
order by simulator, experiment, model, a_max, kind, share, vtype
