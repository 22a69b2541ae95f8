-- saturation: saturation headway, saturation flow and start-up lost time per run and detector
-- inputs: discharge_headways (the view of queries/intermediate/discharge_headways.sql), runs
-- grain: one row per (run_id, detector); SUMO cycles of one run are pooled
-- units: seconds, vehicles per hour per lane (a detector covers one lane)
-- outputs: run_id, case_id, simulator, scenario, experiment, model, a_max (m/s2), kind,
--   share, placement, replicate, detector, n_cycles, n_vehicles, max_position,
--   n_saturated_headways, saturation_headway_s (s), saturation_flow_veh_per_h (veh/h/lane),
--   start_up_lost_time_s (s), mean_first_headways_s (s, list of the mean headway at
--   positions 1..lost_time_positions)
-- notes: see docs/analytics.md.
--   the queue positions and headways of discharge_headways.sql
--   (position 1 measured from the start of green). As in the HCM, the saturation headway is the
--   mean headway of positions >= saturation_from_position (5) over every cycle of the run, the
--   saturation flow is 3600 / saturation headway, and the start-up lost time is
--   sum over positions 1..lost_time_positions (4) of (mean headway at that position - saturation
--   headway); null when a position is missing. The mean over cycles is taken per position first.
-- tunables: discharge_max_headway_s (10), discharge_signal ('signal_1'),
--   saturation_from_position (5), lost_time_positions (4)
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
            as saturation_from_position,
        cast(coalesce(getvariable('lost_time_positions'), 4) as bigint) as lost_time_positions
),

per_position as (
    select run_id, detector, position, avg(headway_s) as mean_headway_s
    from headways
    group by run_id, detector, position
),

saturated as (
    select h.run_id, h.detector, count(*) as n_saturated_headways,
        avg(h.headway_s) as saturation_headway_s
    from headways as h
    cross join metric_params as p
    where h.position >= p.saturation_from_position
    group by h.run_id, h.detector
),

start_up as (
    select
        pp.run_id,
        pp.detector,
        count(*) as n_start_up_positions,
        sum(pp.mean_headway_s) as start_up_headways_s,
        list(pp.mean_headway_s order by pp.position) as mean_first_headways_s
    from per_position as pp
    cross join metric_params as p
    where pp.position <= p.lost_time_positions
    group by pp.run_id, pp.detector
),

totals as (
    select
        run_id,
        any_value(case_id) as case_id,
        detector,
        count(distinct cycle) as n_cycles,
        count(*) as n_vehicles,
        max(position) as max_position
    from headways
    group by run_id, detector
),

final as (
    select
        t.run_id,
        t.case_id,
        r.simulator,
        r.scenario,
        r.experiment,
        r.model,
        r.a_max,
        r.kind,
        r.share,
        r.placement,
        r.replicate,
        t.detector,
        t.n_cycles,
        t.n_vehicles,
        t.max_position,
        coalesce(s.n_saturated_headways, 0) as n_saturated_headways,
        s.saturation_headway_s,
        case when s.saturation_headway_s > 0 then 3600.0 / s.saturation_headway_s end
            as saturation_flow_veh_per_h,
        case
            when u.n_start_up_positions = p.lost_time_positions
                then u.start_up_headways_s - p.lost_time_positions * s.saturation_headway_s
        end as start_up_lost_time_s,
        u.mean_first_headways_s
    from totals as t
    cross join metric_params as p
    inner join runs as r on t.run_id = r.run_id
    left join saturated as s on t.run_id = s.run_id and t.detector = s.detector
    left join start_up as u on t.run_id = u.run_id and t.detector = u.detector
)

select * from final
order by run_id, detector
