-- hires_discharge: queue discharge headways over stop-bar presence detectors of any log
-- inputs: hires_events (the view of queries/intermediate/hires_events.sql), detector_config
--   (the view of queries/intermediate/detector_config.sql), hires_cycles (the view of
--   queries/intermediate/hires_cycles.sql)
-- grain: one row per (run_id, device, phase, detector, cycle, position): one vehicle of the
--   queue a saturated green discharges over one stop-bar presence detector (one lane)
-- units: seconds
-- outputs: run_id, device, phase, detector (channel), cycle, green_start_s (s), position
--   (1 = the first vehicle to leave the detector after the begin green), t_s (s, the
--   detector off event), time_since_green_s (s), headway_s (s; position 1 from the begin
--   green)
-- notes: see docs/atspm.md. A green is saturated on a detector when the detector is
--   occupied at the begin green (its last on/off event before it is an on: a queue
--   stands on the stop bar). Its vehicles are the detector's off events (the rear leaving
--   the stop-bar zone) from the begin green to the begin yellow; the queue ends at the
--   first headway longer than hires_discharge_max_headway_s. With a detection zone of
--   length L, position 1's headway includes the time to clear L.
-- tunables: hires_discharge_max_headway_s (4)
with
params as (
    select cast(coalesce(getvariable('hires_discharge_max_headway_s'), 4) as double)
        as max_headway_s
),

presence as (
    -- an integer key per detector and phase: the joins and windows below sort integers
    select *, row_number() over (order by run_id, device, channel, phase) as detector_key
    from (
        select distinct run_id, device, channel, phase
        from detector_config
        where function = 'stop_bar_presence'
    )
),

detector_events as materialized (
    select p.detector_key, h.t_s, h.event_id
    from hires_events as h
    inner join presence as p
        on h.run_id = p.run_id and h.device = p.device and h.parameter = p.channel
    where h.event_id between 81 and 82
),

greens as (
    select
        p.detector_key, c.run_id, c.device, c.phase, p.channel as detector, c.cycle,
        c.green_start_s, coalesce(c.yellow_start_s, c.next_green_s) as green_end_s
    from hires_cycles as c
    inner join presence as p
        on c.run_id = p.run_id and c.device = p.device and c.phase = p.phase
    where coalesce(c.yellow_start_s, c.next_green_s) is not null
),

occupied_at_green as (
    -- the detector's last on/off event before the begin green
    select g.*, coalesce(d.event_id = 82, false) as occupied
    from greens as g
    asof left join detector_events as d
        on d.detector_key = g.detector_key and d.t_s < g.green_start_s
),

departures as (
    -- each off event within an occupied green: the greens of one detector are disjoint, so
    -- an off belongs to the last non-empty green starting at or before it, when before its
    -- end
    select
        g.detector_key, g.run_id, g.device, g.phase, g.detector, g.cycle, g.green_start_s,
        d.t_s,
        row_number() over w as position,
        d.t_s - coalesce(lag(d.t_s) over w, g.green_start_s) as headway_s
    from detector_events as d
    asof inner join (
        select * from occupied_at_green where occupied and green_end_s > green_start_s
    ) as g
        on d.detector_key = g.detector_key and d.t_s >= g.green_start_s
    where d.event_id = 81 and d.t_s < g.green_end_s
    window w as (partition by g.detector_key, g.cycle order by d.t_s)
),

queued as (
    -- the queue ends before the first headway longer than the maximum
    select
        h.*,
        min(h.position) filter (where h.headway_s > p.max_headway_s) over (
            partition by h.detector_key, h.cycle
        ) as first_long
    from departures as h
    cross join params as p
),

final as (
    select
        run_id,
        device,
        phase,
        detector,
        cycle,
        green_start_s,
        position,
        t_s,
        t_s - green_start_s as time_since_green_s,
        headway_s
    from queued
    where first_long is null or position < first_long
)

select * from final
order by run_id, device, phase, detector, cycle, position
