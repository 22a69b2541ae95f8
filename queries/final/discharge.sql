-- discharge: mean discharge headway by queue position after green, across the runs of a config
-- inputs: discharge_headways (the view of queries/intermediate/discharge_headways.sql), runs
-- grain: one row per (case_id, detector, position); case_id is runs.case_id (one
--   configuration over its orderings and seeds)
-- units: seconds, vehicles per hour per lane
-- outputs: case_id, simulator, scenario, experiment, model, a_max (m/s2), kind, share,
--   placement, detector, position (1 = first after green), n_runs, n_cycles, n_headways,
--   mean_headway_s (s), sd_headway_s (s, sample), min_headway_s (s), max_headway_s (s),
--   mean_time_since_green_s (s), flow_veh_per_h (3600 / mean headway, veh/h/lane),
--   share_equipped (share of acc/cacc vehicles at this position)
-- notes: see docs/analytics.md.
--   the queue positions and headways of discharge_headways.sql
--   (position 1 measured from the start of green; every cycle of every run counts once).
-- tunables: discharge_max_headway_s (10), discharge_signal ('signal_1')
with
headways as (
    -- the discharging queue, one row per crossing: queries/intermediate/discharge_headways.sql
    select
        run_id,
        case_id,
        detector,
        cycle,
        green_start_s,
        position,
        veh_id,
        vtype,
        leader_vtype,
        time_since_green_s,
        headway_s
    from discharge_headways
),

configs as (
    select
        case_id,
        any_value(simulator) as simulator,
        any_value(scenario) as scenario,
        any_value(experiment) as experiment,
        any_value(model) as model,
        any_value(a_max) as a_max,
        any_value(kind) as kind,
        any_value(share) as share,
        any_value(placement) as placement
    from runs
    group by case_id
),

by_position as (
    select
        case_id,
        detector,
        position,
        count(distinct run_id) as n_runs,
        count(distinct (run_id, cycle)) as n_cycles,
        count(*) as n_headways,
        avg(headway_s) as mean_headway_s,
        stddev_samp(headway_s) as sd_headway_s,
        min(headway_s) as min_headway_s,
        max(headway_s) as max_headway_s,
        avg(time_since_green_s) as mean_time_since_green_s,
        avg(case when vtype in ('acc', 'cacc') then 1.0 else 0.0 end) as share_equipped
    from headways
    group by case_id, detector, position
),

final as (
    select
        b.case_id,
        c.simulator,
        c.scenario,
        c.experiment,
        c.model,
        c.a_max,
        c.kind,
        c.share,
        c.placement,
        b.detector,
        b.position,
        b.n_runs,
        b.n_cycles,
        b.n_headways,
        b.mean_headway_s,
        b.sd_headway_s,
        b.min_headway_s,
        b.max_headway_s,
        b.mean_time_since_green_s,
        case when b.mean_headway_s > 0 then 3600.0 / b.mean_headway_s end as flow_veh_per_h,
        b.share_equipped
    from by_position as b
    inner join configs as c on b.case_id = c.case_id
)

select * from final
order by
    simulator, experiment, model, a_max, kind, share, placement, case_id, detector, position
