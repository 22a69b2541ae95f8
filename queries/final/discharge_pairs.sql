-- discharge_pairs: discharge headways by vehicle type and type of the vehicle in front
-- inputs: discharge_headways (the view of queries/intermediate/discharge_headways.sql), runs
-- grain: one row per (case_id, detector, vtype, leader_vtype); 'all' in vtype and/or
--   leader_vtype marks the rows that pool over that column (case_id as in discharge.sql)
-- units: seconds, vehicles per hour per lane
-- outputs: case_id, simulator, scenario, experiment, model, a_max (m/s2), kind, share,
--   placement, detector, vtype, leader_vtype, n_headways, mean_headway_s (s),
--   n_saturated_headways, saturation_headway_s (s), sd_saturated_headway_s (s),
--   saturation_flow_veh_per_h (veh/h/lane)
-- notes: see docs/analytics.md.
--   positions and headways of discharge_headways.sql. Only
--   positions >= 2 count (a vehicle-to-vehicle headway; position 1 is timed from green). The
--   leader is the vehicle that crossed the same detector just before in the same cycle.
--   n_headways / mean_headway_s: all positions >= 2; the saturated columns: positions >=
--   saturation_from_position (5), as in saturation.sql.
-- tunables: discharge_max_headway_s (10), discharge_signal ('signal_1'),
--   saturation_from_position (5)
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

metric_params as (
    select
        cast(coalesce(getvariable('saturation_from_position'), 5) as bigint)
            as saturation_from_position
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

following as (
    select
        h.*,
        h.position >= p.saturation_from_position as saturated
    from headways as h
    cross join metric_params as p
    where h.position >= 2
),

by_pair as (
    select
        case_id,
        detector,
        case when grouping(vtype) = 1 then 'all' else vtype end as vtype,
        case when grouping(leader_vtype) = 1 then 'all' else leader_vtype end as leader_vtype,
        count(*) as n_headways,
        avg(headway_s) as mean_headway_s,
        count(*) filter (where saturated) as n_saturated_headways,
        avg(headway_s) filter (where saturated) as saturation_headway_s,
        stddev_samp(headway_s) filter (where saturated) as sd_saturated_headway_s
    from following
    group by grouping sets (
        (case_id, detector, vtype, leader_vtype),
        (case_id, detector, vtype),
        (case_id, detector, leader_vtype),
        (case_id, detector)
    )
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
        b.vtype,
        b.leader_vtype,
        b.n_headways,
        b.mean_headway_s,
        b.n_saturated_headways,
        b.saturation_headway_s,
        b.sd_saturated_headway_s,
        case when b.saturation_headway_s > 0 then 3600.0 / b.saturation_headway_s end
            as saturation_flow_veh_per_h
    from by_pair as b
    inner join configs as c on b.case_id = c.case_id
)

select * from final
order by
    simulator, experiment, model, a_max, kind, share, placement, case_id, detector, vtype,
    leader_vtype
