-- hires_saturation: saturation headway and flow, start-up lost time from stop-bar presence
-- inputs: hires_discharge (the view of queries/intermediate/hires_discharge.sql), runs
-- grain: one row per (run_id, device, phase, detector) with a saturated green
-- units: seconds, vehicles per hour per lane
-- outputs: run_id, simulator, scenario, model, kind, share, device, phase, detector,
--   n_cycles, n_vehicles, n_saturated_headways, saturation_headway_s (s),
--   saturation_flow_veh_per_h (veh/h/lane), start_up_lost_time_s (s)
-- notes: see docs/atspm.md. As saturation.sql (HCM): the saturation headway is the mean
--   headway of positions >= saturation_from_position (5) over the saturated greens, the
--   start-up lost time the sum over positions 1..lost_time_positions (4) of (the mean
--   headway at that position - the saturation headway), null when a position is missing.
-- tunables: hires_discharge_max_headway_s (4), saturation_from_position (5),
--   lost_time_positions (4)
with
params as (
    select
        cast(coalesce(getvariable('saturation_from_position'), 5) as bigint) as from_position,
        cast(coalesce(getvariable('lost_time_positions'), 4) as bigint) as lost_positions
),

headways as materialized (
    -- the discharge once (a view read twice is computed twice)
    select * from hires_discharge
),

per_position as (
    select run_id, device, phase, detector, position, avg(headway_s) as mean_headway_s
    from headways
    group by all
),

saturated as (
    select
        h.run_id, h.device, h.phase, h.detector,
        count(*) as n_saturated_headways, avg(h.headway_s) as saturation_headway_s
    from headways as h
    cross join params as p
    where h.position >= p.from_position
    group by all
),

start_up as (
    select
        pp.run_id, pp.device, pp.phase, pp.detector,
        count(*) as n_positions, sum(pp.mean_headway_s) as start_up_s
    from per_position as pp
    cross join params as p
    where pp.position <= p.lost_positions
    group by all
),

totals as (
    select
        run_id, device, phase, detector,
        count(distinct cycle) as n_cycles, count(*) as n_vehicles
    from headways
    group by all
),

final as (
    select
        t.run_id,
        r.simulator,
        r.scenario,
        r.model,
        r.kind,
        r.share,
        t.device,
        t.phase,
        t.detector,
        t.n_cycles,
        t.n_vehicles,
        coalesce(s.n_saturated_headways, 0) as n_saturated_headways,
        s.saturation_headway_s,
        3600.0 / nullif(s.saturation_headway_s, 0) as saturation_flow_veh_per_h,
        case when u.n_positions = p.lost_positions
            then u.start_up_s - p.lost_positions * s.saturation_headway_s
        end as start_up_lost_time_s
    from totals as t
    cross join params as p
    inner join runs as r on t.run_id = r.run_id
    left join saturated as s
        on t.run_id = s.run_id and t.device = s.device and t.phase = s.phase
        and t.detector = s.detector
    left join start_up as u
        on t.run_id = u.run_id and t.device = u.device and t.phase = u.phase
        and t.detector = u.detector
)

select * from final
order by run_id, device, phase, detector
