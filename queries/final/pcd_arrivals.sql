-- pcd_arrivals: each vehicle arrival of a Purdue Coordination Diagram, within its cycle
-- inputs: hires_events (the view of queries/intermediate/hires_events.sql), detector_config
--   (the view of queries/intermediate/detector_config.sql), pcd_cycles (the view of
--   queries/final/pcd_cycles.sql)
-- grain: one row per arrival (on event, 82) that falls in a cycle of pcd_cycles
-- units: seconds
-- outputs: run_id, device, phase, cycle, detector (channel), t_s (s, at the stop bar),
--   timestamp (the same on the log's clock), time_in_cycle_s (s since the cycle's begin
--   red clearance), on_green (between the green and the yellow offsets)
-- notes: see docs/atspm.md. Arrivals: the phase's advance detectors, projected to the stop
--   bar at aog_speed_m_per_s as in arrivals_on_green.sql; a phase without advance detectors
--   uses all its detectors (stop bar, no projection).
-- tunables: aog_speed_m_per_s (13.4)
with
params as (
    select cast(coalesce(getvariable('aog_speed_m_per_s'), 13.4) as double) as speed_m_per_s
),

phase_detectors as (
    select
        run_id, device, channel, phase, function, distance_m,
        bool_or(function = 'advance_count') over (partition by run_id, device, phase)
            as phase_has_advance
    from detector_config
),

chosen as (
    select run_id, device, channel, phase,
        max(case when function = 'advance_count' then distance_m end) as distance_m
    from phase_detectors
    where function = 'advance_count' or not phase_has_advance
    group by run_id, device, channel, phase
),

arrivals as (
    select
        h.run_id,
        h.device,
        c.phase,
        h.parameter as detector,
        h.t_s + coalesce(c.distance_m, 0) / p.speed_m_per_s as t_s,
        h.timestamp + to_microseconds(
            cast(round(coalesce(c.distance_m, 0) / p.speed_m_per_s * 1e6) as bigint)
        ) as timestamp
    from hires_events as h
    inner join chosen as c
        on h.run_id = c.run_id and h.device = c.device and h.parameter = c.channel
    cross join params as p
    where h.event_id = 82
),

final as (
    select
        a.run_id,
        a.device,
        a.phase,
        y.cycle,
        a.detector,
        a.t_s,
        a.timestamp,
        a.t_s - y.cycle_start_s as time_in_cycle_s,
        a.t_s - y.cycle_start_s >= y.green_offset_s and a.t_s - y.cycle_start_s < y.yellow_offset_s
            as on_green
    from arrivals as a
    inner join pcd_cycles as y
        on a.run_id = y.run_id and a.device = y.device and a.phase = y.phase
        and a.t_s >= y.cycle_start_s and a.t_s < y.cycle_start_s + y.cycle_length_s
)

select * from final
order by run_id, device, phase, t_s, detector
