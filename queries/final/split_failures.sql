-- split_failures: ATSPM split failures per phase and cycle from stop-bar presence detectors
-- inputs: hires_events (the view of queries/intermediate/hires_events.sql), detector_config
--   (the view of queries/intermediate/detector_config.sql), runs (the log's origin and end)
-- grain: one row per (run_id, device, phase, cycle) with a complete cycle (begin green,
--   one begin yellow, the end of the red window)
-- units: seconds, ratios 0-1
-- outputs: run_id, device, phase, cycle, t_s (s, the end of the red window), timestamp (the
--   same on the log's clock), bin_start (timestamp, its 15-minute bin), green_s (s),
--   green_occupancy (ratio 0-1), red_occupancy (ratio 0-1), split_failure (boolean)
-- notes: see docs/atspm.md. A cycle fails when the occupancy of the green and the occupancy
--   of the first split_failure_red_s of red clearance both reach their thresholds. As the
--   atspm package computes it, by approach: the phase's stop-bar presence detectors are
--   one (occupied when any is); missing on/off events are imputed per detector (an on
--   after an on within 2 s gets an off at the same instant, after more than 2 s an off
--   halfway; an off after an off an on halfway; a first off an on 1 ms before it; an on
--   and an off of one detector at the same instant: the off first); a cycle
--   runs from a begin green (1) to the next; its red window ends split_failure_red_s after
--   the begin red clearance (10), and only before the end of the bin of the run's end (an
--   imported log's last event, a simulation's duration); a cycle counts with exactly one
--   begin yellow (8) and one red-window end and the detector state known throughout.
--   Occupancy of the red window = occupied time between
--   10 and its end / split_failure_red_s.
-- tunables: split_failure_red_s (5), split_failure_green_threshold (0.80),
--   split_failure_red_threshold (0.80), atspm_bin_minutes (15)
with
params as (
    select
        cast(coalesce(getvariable('split_failure_red_s'), 5) as double) as red_s,
        cast(coalesce(getvariable('split_failure_green_threshold'), 0.80) as double)
            as green_threshold,
        cast(coalesce(getvariable('split_failure_red_threshold'), 0.80) as double)
            as red_threshold,
        cast(coalesce(getvariable('atspm_bin_minutes'), 15) as integer) as bin_minutes
),

log as materialized (
    -- the log once (a view read twice is computed twice)
    select run_id, device, t_s, event_id, parameter
    from hires_events
    where event_id between 81 and 82 or event_id = 1 or event_id = 8 or event_id = 10
),

presence as (
    select distinct run_id, device, channel, phase
    from detector_config
    where function = 'stop_bar_presence'
),

detector_events as (
    select h.run_id, h.device, h.parameter as detector, p.phase, h.t_s, h.event_id
    from log as h
    inner join presence as p
        on h.run_id = p.run_id and h.device = p.device and h.parameter = p.channel
    where h.event_id in (81, 82)
),

lagged as (
    select
        *,
        lag(event_id) over w as previous_event_id,
        t_s - lag(t_s) over w as previous_gap_s
    from detector_events
    window w as (partition by run_id, device, detector, phase order by t_s, event_id)
),

combined as (
    select run_id, device, detector, phase, t_s, event_id from detector_events
    union all
    select run_id, device, detector, phase, t_s, 81
    from lagged
    where event_id = 82 and previous_event_id = 82 and previous_gap_s <= 2.0
    union all
    select run_id, device, detector, phase, t_s - previous_gap_s / 2, 81
    from lagged
    where event_id = 82 and previous_event_id = 82 and previous_gap_s > 2.0
    union all
    select run_id, device, detector, phase, t_s - previous_gap_s / 2, 82
    from lagged
    where event_id = 81 and previous_event_id = 81
),

imputed as (
    select * from combined
    union all
    select run_id, device, detector, phase, t_s - 0.001, 82
    from (
        select *, row_number() over (
            partition by run_id, device, detector, phase order by t_s, event_id
        ) as row_number
        from combined
    )
    where row_number = 1 and event_id = 81
),

approach_states as (
    select
        run_id,
        device,
        phase,
        t_s,
        case when sum(case when event_id = 82 then 1 else -1 end) over (
            partition by run_id, device, phase order by t_s
        ) > 0 then 82 else 81 end as event_id
    from imputed
),

phase_events as (
    select h.run_id, h.device, h.parameter as phase, h.t_s, h.event_id
    from log as h
    inner join (select distinct run_id, device, phase from presence) as p
        on h.run_id = p.run_id and h.device = p.device and h.parameter = p.phase
    where h.event_id in (1, 8, 10)
),

cutoffs as (
    -- a red window ends before the end of the bin of the run's end (an imported log: its
    -- last event, count_window_start_s + duration_s; a simulation: duration_s)
    select
        r.run_id,
        (floor(
            case when r.simulator = 'hires' then r.count_window_start_s + r.duration_s
                else r.duration_s end / (60.0 * p.bin_minutes)
        ) + 1) * 60.0 * p.bin_minutes as cutoff_s
    from runs as r
    cross join params as p
),

barriers as (
    select e.run_id, e.device, e.phase, e.t_s + p.red_s as t_s, 11 as event_id
    from phase_events as e
    cross join params as p
    inner join cutoffs as c on e.run_id = c.run_id
    where e.event_id = 10 and e.t_s + p.red_s < c.cutoff_s
),

sequence as (
    select
        *,
        case when event_id = 81 then 0 when event_id = 82 then 1 end as detector_change
    from (
        select * from phase_events
        union all
        select * from approach_states
        union all
        select * from barriers
    )
),

with_groups as (
    select
        *,
        sum(case when event_id = 1 then 1 else 0 end) over w as cycle,
        count(detector_change) over w as detector_group
    from sequence
    window w as (partition by run_id, device, phase order by t_s, event_id)
),

with_states as (
    select
        *,
        max(case when event_id < 81 then event_id else 0 end) over (
            partition by run_id, device, phase, cycle order by t_s, event_id
        ) as signal_state,
        max(detector_change) over (
            partition by run_id, device, phase, detector_group order by t_s, event_id
        ) as detector_state,
        lead(t_s) over (partition by run_id, device, phase order by t_s, event_id) - t_s
            as duration_s
    from with_groups
),

valid_cycles as (
    select run_id, device, phase, cycle
    from with_states
    where cycle > 0
    group by run_id, device, phase, cycle
    having count(*) filter (where event_id = 8) = 1
        and count(*) filter (where event_id = 11) = 1
        and count(*) filter (where detector_state is null) = 0
),

per_cycle as (
    select
        s.run_id,
        s.device,
        s.phase,
        s.cycle,
        max(s.t_s) filter (where s.signal_state in (1, 10) or s.event_id = 11) as t_s,
        coalesce(sum(s.duration_s) filter (where s.signal_state = 1 and s.detector_state = 1), 0)
            as green_on_s,
        coalesce(sum(s.duration_s) filter (where s.signal_state = 1), 0) as green_s,
        coalesce(sum(s.duration_s) filter (where s.signal_state = 10 and s.detector_state = 1), 0)
            as red_on_s
    from with_states as s
    inner join valid_cycles as v
        on s.run_id = v.run_id and s.device = v.device and s.phase = v.phase
        and s.cycle = v.cycle
    group by s.run_id, s.device, s.phase, s.cycle
),

origins as (
    select
        run_id,
        coalesce(
            try_cast(json_extract_string(config_json, '$.origin') as timestamp),
            timestamp '1970-01-01 00:00:00'
        ) as origin
    from runs
),

final as (
    select
        c.run_id,
        c.device,
        c.phase,
        c.cycle,
        c.t_s,
        o.origin + to_microseconds(cast(round(c.t_s * 1e6) as bigint)) as timestamp,
        time_bucket(
            to_minutes(p.bin_minutes),
            o.origin + to_microseconds(cast(round(c.t_s * 1e6) as bigint))
        ) as bin_start,
        c.green_s,
        c.green_on_s / c.green_s as green_occupancy,
        c.red_on_s / p.red_s as red_occupancy,
        c.green_on_s / c.green_s >= p.green_threshold and c.red_on_s / p.red_s >= p.red_threshold
            as split_failure
    from per_cycle as c
    inner join origins as o on c.run_id = o.run_id
    cross join params as p
)

select * from final
order by run_id, device, phase, cycle
