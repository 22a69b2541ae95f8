-- split_failures: ATSPM split failures per phase and cycle from stop-bar presence detectors
-- inputs: hires_events (the view of queries/intermediate/hires_events.sql), detector_config
--   (the view of queries/intermediate/detector_config.sql), runs (the log's end), run_origins
--   (the view of queries/intermediate/run_origins.sql: the log's origin)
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

presence as (
    -- integer keys: detector_key per detector and phase, approach_key per phase (the
    -- window functions below sort integers, not run ids and device names)
    select
        run_id, device, channel, phase,
        cast(row_number() over (order by run_id, device, channel, phase) as integer)
            as detector_key,
        cast(dense_rank() over (order by run_id, device, phase) as integer) as approach_key
    from (
        select distinct run_id, device, channel, phase
        from detector_config
        where function = 'stop_bar_presence'
    )
),

approaches as (
    select distinct run_id, device, phase, approach_key from presence
),

detector_events as (
    select p.detector_key, p.approach_key, h.t_s, h.event_id
    from hires_events as h
    inner join presence as p
        on h.run_id = p.run_id and h.device = p.device and h.parameter = p.channel
    where h.event_id between 81 and 82
),

lagged as (
    -- one pass per detector: the previous event (imputations) and whether the detector's
    -- first event, after imputation, is an off (a first off; or two ons at its first
    -- instant, whose imputed off comes first)
    select
        *,
        lag(event_id) over w as previous_event_id,
        t_s - lag(t_s) over w as previous_gap_s,
        lag(event_id) over w is null and (
            event_id = 81 or (lead(event_id) over w = 82 and lead(t_s) over w = t_s)
        ) as first_off
    from detector_events
    window w as (partition by detector_key order by t_s, event_id)
),

imputed as (
    -- +1 for an on, -1 for an off, imputed ones included
    select approach_key, t_s, cast(case when event_id = 82 then 1 else -1 end as tinyint) as change
    from detector_events
    union all
    select approach_key, t_s, -1
    from lagged
    where event_id = 82 and previous_event_id = 82 and previous_gap_s <= 2.0
    union all
    select approach_key, t_s - previous_gap_s / 2, -1
    from lagged
    where event_id = 82 and previous_event_id = 82 and previous_gap_s > 2.0
    union all
    select approach_key, t_s - previous_gap_s / 2, 1
    from lagged
    where event_id = 81 and previous_event_id = 81
    union all
    select approach_key, t_s - 0.001, 1
    from lagged
    where first_off
),

approach_changes as (
    -- the approach (any of its detectors occupied) after every change of an instant: the
    -- changes of one instant are peers, after every phase event of that instant
    select approach_key, t_s, 90 as event_id, change from imputed
),

phase_events as (
    select a.approach_key, h.t_s, h.event_id, 0 as change
    from hires_events as h
    inner join approaches as a
        on h.run_id = a.run_id and h.device = a.device and h.parameter = a.phase
    where h.event_id in (1, 8, 10)
),

cutoffs as (
    -- a red window ends before the end of the bin of the run's end (an imported log: its
    -- last event, count_window_start_s + duration_s; a simulation: duration_s)
    select
        a.approach_key,
        (floor(
            case when r.simulator = 'hires' then r.count_window_start_s + r.duration_s
                else r.duration_s end / (60.0 * p.bin_minutes)
        ) + 1) * 60.0 * p.bin_minutes as cutoff_s
    from runs as r
    inner join approaches as a on r.run_id = a.run_id
    cross join params as p
),

barriers as (
    select e.approach_key, e.t_s + p.red_s as t_s, 11 as event_id, 0 as change
    from phase_events as e
    cross join params as p
    inner join cutoffs as c on e.approach_key = c.approach_key
    where e.event_id = 10 and e.t_s + p.red_s < c.cutoff_s
),

signals as (
    -- the phase's own events (small): the cycle (count of 1 so far) and the signal state
    -- (the highest of 1, 8, 10, 11 since the cycle's 1), as cycle * 100 + state
    select
        approach_key, t_s, event_id, change,
        cycle * 100 + max(event_id) over (
            partition by approach_key, cycle order by t_s, event_id
        ) as signal_code
    from (
        select
            *,
            sum(case when event_id = 1 then 1 else 0 end) over (
                partition by approach_key order by t_s, event_id
            ) as cycle
        from (select * from phase_events union all select * from barriers)
    )
),

with_states as (
    -- one pass per approach in time order (ties: phase events first, an instant's change
    -- last): the signal's cycle and state of its last event so far, the approach's state
    -- after its last change (null before any), the time to the next row
    select
        *,
        coalesce(last_value(signal_code ignore nulls) over w, 0) as code,
        case when last_value(case when event_id = 90 then 1 end ignore nulls) over w = 1
            then case when sum(change) over w > 0 then 1 else 0 end
        end as detector_state,
        lead(t_s) over w - t_s as duration_s
    from (
        select * from signals
        union all
        select *, cast(null as bigint) from approach_changes
    )
    window w as (partition by approach_key order by t_s, event_id)
),

signal_states as (
    select *, code // 100 as cycle, code % 100 as signal_state from with_states
),

per_cycle as (
    -- a cycle counts with one 8, one end of the red window and the detector state known
    select
        approach_key,
        cycle,
        max(t_s) filter (where signal_state in (1, 10) or event_id = 11) as t_s,
        coalesce(sum(duration_s) filter (where signal_state = 1 and detector_state = 1), 0)
            as green_on_s,
        coalesce(sum(duration_s) filter (where signal_state = 1), 0) as green_s,
        coalesce(sum(duration_s) filter (where signal_state = 10 and detector_state = 1), 0)
            as red_on_s
    from signal_states
    where cycle > 0
    group by approach_key, cycle
    having count(*) filter (where event_id = 8) = 1
        and count(*) filter (where event_id = 11) = 1
        and count(*) filter (where detector_state is null) = 0
),

origins as (
    select run_id, origin from run_origins
),

final as (
    select
        a.run_id,
        a.device,
        a.phase,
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
    inner join approaches as a on c.approach_key = a.approach_key
    inner join origins as o on a.run_id = o.run_id
    cross join params as p
)

select * from final
order by run_id, device, phase, cycle
