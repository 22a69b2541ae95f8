-- yellow_red_actuations: stop-bar actuations in green, yellow and red, by offset from red
-- inputs: hires_events (the view of queries/intermediate/hires_events.sql), detector_config
--   (the view of queries/intermediate/detector_config.sql)
-- grain: one row per (run_id, device, bin of the cycle's begin red clearance, phase, signal
--   state, red offset rounded to 0.5 s)
-- units: seconds, counts; bins of 15 minutes
-- outputs: run_id, device, bin_start (timestamp of the bin of the cycle's begin red
--   clearance), phase, signal_state (1 green, 8 yellow, 10 red), red_offset_s (s from the
--   begin red clearance, rounded to 0.5 s; negative before it), actuations (count)
-- notes: see docs/atspm.md. ATSPM's yellow and red actuations as the atspm package counts
--   them: the on events (82) of the phase's yellow-red detectors (the imported
--   configuration's Yellow_Red detectors where a device has any, else its stop-bar count
--   detectors), each cycle from a begin green (1) to the next, its state the last of 1, 8,
--   10 seen (ties: the phase event first); only cycles with exactly one 1, 8 and 10.
-- tunables: atspm_bin_minutes (15)
with
params as (
    select cast(coalesce(getvariable('atspm_bin_minutes'), 15) as integer) as bin_minutes
),

log as materialized (
    -- the log once (a view read twice is computed twice)
    select run_id, device, t_s, timestamp, event_id, parameter
    from hires_events
    where event_id = 82 or event_id = 1 or event_id = 8 or event_id = 10
),

labelled as (
    select
        run_id,
        device,
        channel,
        phase,
        bool_or(label = 'Yellow_Red') over (partition by run_id, device) as device_has_label,
        label,
        function
    from detector_config
),

yr_detectors as (
    select
        *,
        -- an integer key per phase: the window below sorts integers, not run ids and devices
        cast(dense_rank() over (order by run_id, device, phase) as integer) as approach_key
    from (
        select distinct run_id, device, channel, phase
        from labelled
        where (device_has_label and label = 'Yellow_Red')
            or (not device_has_label and function = 'stop_bar_count')
    )
),

approaches as (
    select distinct run_id, device, phase, approach_key from yr_detectors
),

actuations as (
    select d.approach_key, h.t_s, h.event_id, cast(null as bigint) as signal_code
    from log as h
    inner join yr_detectors as d
        on h.run_id = d.run_id and h.device = d.device and h.parameter = d.channel
    where h.event_id = 82
),

phase_events as (
    select a.approach_key, h.t_s, h.timestamp, h.event_id
    from log as h
    inner join approaches as a
        on h.run_id = a.run_id and h.device = a.device and h.parameter = a.phase
    where h.event_id in (1, 8, 10)
),

signals as (
    -- the phase's own events (small): the cycle (count of 1 so far) and the signal state
    -- (the highest of 1, 8, 10 since the cycle's 1), as cycle * 100 + state
    select
        *,
        cycle * 100 + max(event_id) over (
            partition by approach_key, cycle order by t_s, event_id
        ) as signal_code
    from (
        select
            *,
            sum(case when event_id = 1 then 1 else 0 end) over (
                partition by approach_key order by t_s, event_id
            ) as cycle
        from phase_events
    )
),

valid_cycles as (
    select approach_key, cycle, min(t_s) filter (where event_id = 10) as red_s,
        min(timestamp) filter (where event_id = 10) as red_timestamp
    from signals
    where cycle > 0
    group by approach_key, cycle
    having count(*) filter (where event_id = 1) = 1
        and count(*) filter (where event_id = 8) = 1
        and count(*) filter (where event_id = 10) = 1
),

with_state as (
    -- each actuation (82, after the phase events of its instant) gets the cycle and state
    -- of the phase's last event before it
    select
        *,
        coalesce(last_value(signal_code ignore nulls) over (
            partition by approach_key order by t_s, event_id
        ), 0) as code
    from (
        select approach_key, t_s, event_id, signal_code from signals
        union all
        select * from actuations
    )
),

final as (
    select
        a.run_id,
        a.device,
        time_bucket(to_minutes(p.bin_minutes), v.red_timestamp) as bin_start,
        a.phase,
        cast(s.code % 100 as integer) as signal_state,
        round(round((s.t_s - v.red_s) * 1000) * 2 / 1000) / 2 as red_offset_s,
        count(*) as actuations
    from with_state as s
    inner join valid_cycles as v
        on s.approach_key = v.approach_key and s.code // 100 = v.cycle
    inner join approaches as a on s.approach_key = a.approach_key
    cross join params as p
    where s.event_id = 82
    group by all
)

select * from final
order by run_id, device, bin_start, phase, signal_state, red_offset_s
