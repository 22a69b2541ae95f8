-- arrivals_on_green: arrivals on green and platoon ratio per phase in time bins (advance detectors)
-- inputs: hires_events (the view of queries/intermediate/hires_events.sql), detector_config
--   (the view of queries/intermediate/detector_config.sql), run_origins (the view of
--   queries/intermediate/run_origins.sql: the log's origin)
-- grain: one row per (run_id, device, bin, phase) with an arrival or green time in the bin
-- units: counts, ratios 0-1, seconds; bins of 15 minutes by the arrival at the stop bar
-- outputs: run_id, device, bin_start (timestamp), phase, arrivals (count), arrivals_on_green
--   (count), percent_aog (ratio 0-1, null without arrivals), green_s (s of green in the
--   bin), green_ratio (green_s / bin length), platoon_ratio (percent_aog / green_ratio,
--   null without green), arrival_type (HCM 1-6)
-- notes: see docs/atspm.md. An arrival is an on event (82) of an advance detector of the
--   phase, projected to the stop bar: t + distance_m / aog_speed_m_per_s (no shift where
--   the distance is unknown, as in a field log without DistanceFromStopBar). It is on green
--   when the phase's last event among begin green (1), begin yellow (8) and begin red
--   clearance (10) before it is a 1 (ties: the phase event first). Green time: from each 1
--   to the phase's next 1 or 8, clipped to bins; a log that ends in green ends it at its
--   bin's end, one that starts in yellow starts that green at its bin's start (as atspm).
--   Arrival type: platoon ratio <= 0.50 1, <= 0.85 2, <= 1.15 3, <= 1.50 4, <= 2.00 5, else 6.
-- tunables: atspm_bin_minutes (15), aog_speed_m_per_s (13.4, 30 mph)
with
params as (
    select
        cast(coalesce(getvariable('atspm_bin_minutes'), 15) as integer) as bin_minutes,
        cast(coalesce(getvariable('aog_speed_m_per_s'), 13.4) as double) as speed_m_per_s
),

log as materialized (
    -- the log once (a view read twice is computed twice)
    select run_id, device, t_s, event_id, parameter
    from hires_events
    where event_id = 82 or event_id = 1 or event_id = 8 or event_id = 10
),

advance as (
    select run_id, device, channel, phase, max(distance_m) as distance_m
    from detector_config
    where function = 'advance_count'
    group by run_id, device, channel, phase
),

approaches as (
    -- an integer key per phase: the window below sorts integers, not run ids and devices
    select
        run_id, device, phase,
        cast(row_number() over (order by run_id, device, phase) as integer) as approach_key
    from (select distinct run_id, device, phase from advance)
),

arrivals as (
    select
        k.approach_key,
        h.t_s + coalesce(a.distance_m, 0) / p.speed_m_per_s as t_s,
        82 as event_id,
        cast(null as bigint) as signal_code
    from log as h
    inner join advance as a
        on h.run_id = a.run_id and h.device = a.device and h.parameter = a.channel
    inner join approaches as k
        on a.run_id = k.run_id and a.device = k.device and a.phase = k.phase
    cross join params as p
    where h.event_id = 82
),

phase_events as (
    select h.run_id, h.device, h.parameter as phase, a.approach_key, h.t_s, h.event_id
    from log as h
    inner join approaches as a
        on h.run_id = a.run_id and h.device = a.device and h.parameter = a.phase
    where h.event_id in (1, 8, 10)
),

origins as (
    select run_id, origin from run_origins
),

signals as (
    -- the phase's own events (small): the cycle (count of 1 so far) and the signal state
    -- (the highest of 1, 8, 10 since the cycle's 1), as cycle * 100 + state
    select
        approach_key, t_s, event_id,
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

with_state as (
    -- each arrival (82, after the phase events of its instant) gets the state of the
    -- phase's last event before it
    select
        *,
        coalesce(last_value(signal_code ignore nulls) over (
            partition by approach_key order by t_s, event_id
        ), 0) % 100 as signal_state
    from (select * from signals union all select * from arrivals)
),

arrival_bins as (
    select
        k.run_id,
        k.device,
        time_bucket(
            to_minutes(p.bin_minutes),
            o.origin + to_microseconds(cast(round(s.t_s * 1e6) as bigint))
        ) as bin_start,
        k.phase,
        count(*) as arrivals,
        count(*) filter (where s.signal_state = 1) as arrivals_on_green
    from with_state as s
    inner join approaches as k on s.approach_key = k.approach_key
    inner join origins as o on k.run_id = o.run_id
    cross join params as p
    where s.event_id = 82
    group by all
),

sequenced as (
    select
        *,
        lag(event_id) over w as previous_event_id,
        lead(t_s) over w as next_t_s
    from phase_events
    where event_id in (1, 8)
    window w as (partition by run_id, device, phase order by t_s, event_id)
),

greens as (
    -- [start, end) of each green in the run's seconds, with the bin length in seconds
    select
        s.run_id, s.device, s.phase, s.t_s as start_s,
        coalesce(s.next_t_s, (floor(s.t_s / (60.0 * p.bin_minutes)) + 1) * 60.0 * p.bin_minutes)
            as end_s
    from sequenced as s
    cross join params as p
    where s.event_id = 1
    union all
    select
        s.run_id, s.device, s.phase,
        floor(s.t_s / (60.0 * p.bin_minutes)) * 60.0 * p.bin_minutes as start_s,
        s.t_s as end_s
    from sequenced as s
    cross join params as p
    where s.event_id = 8 and (s.previous_event_id is null or s.previous_event_id = 8)
),

green_bins as (
    select
        g.run_id,
        g.device,
        g.phase,
        b.bin_index,
        sum(
            least(g.end_s, (b.bin_index + 1) * 60.0 * p.bin_minutes)
            - greatest(g.start_s, b.bin_index * 60.0 * p.bin_minutes)
        ) as green_s
    from greens as g
    cross join params as p
    cross join lateral (
        select unnest(range(
            cast(floor(g.start_s / (60.0 * p.bin_minutes)) as bigint),
            cast(ceil(g.end_s / (60.0 * p.bin_minutes)) as bigint)
        )) as bin_index
    ) as b
    where g.end_s > g.start_s
    group by all
),

green_by_bin as (
    select
        g.run_id,
        g.device,
        o.origin + to_minutes(cast(g.bin_index * p.bin_minutes as integer)) as bin_start,
        g.phase,
        g.green_s
    from green_bins as g
    inner join origins as o on g.run_id = o.run_id
    cross join params as p
    where g.green_s > 0
),

joined as (
    select
        coalesce(a.run_id, g.run_id) as run_id,
        coalesce(a.device, g.device) as device,
        coalesce(a.bin_start, g.bin_start) as bin_start,
        coalesce(a.phase, g.phase) as phase,
        coalesce(a.arrivals, 0) as arrivals,
        coalesce(a.arrivals_on_green, 0) as arrivals_on_green,
        coalesce(g.green_s, 0) as green_s
    from arrival_bins as a
    full outer join green_by_bin as g
        on a.run_id = g.run_id and a.device = g.device and a.bin_start = g.bin_start
        and a.phase = g.phase
),

final as (
    select
        j.run_id,
        j.device,
        j.bin_start,
        j.phase,
        j.arrivals,
        j.arrivals_on_green,
        case when j.arrivals > 0 then j.arrivals_on_green / j.arrivals end as percent_aog,
        j.green_s,
        j.green_s / (60.0 * p.bin_minutes) as green_ratio,
        case when j.arrivals > 0 and j.green_s > 0
            then (j.arrivals_on_green / j.arrivals) / (j.green_s / (60.0 * p.bin_minutes))
        end as platoon_ratio,
        case
            when j.arrivals = 0 or j.green_s <= 0 then null
            when (j.arrivals_on_green / j.arrivals) / (j.green_s / (60.0 * p.bin_minutes))
                <= 0.50 then 1
            when (j.arrivals_on_green / j.arrivals) / (j.green_s / (60.0 * p.bin_minutes))
                <= 0.85 then 2
            when (j.arrivals_on_green / j.arrivals) / (j.green_s / (60.0 * p.bin_minutes))
                <= 1.15 then 3
            when (j.arrivals_on_green / j.arrivals) / (j.green_s / (60.0 * p.bin_minutes))
                <= 1.50 then 4
            when (j.arrivals_on_green / j.arrivals) / (j.green_s / (60.0 * p.bin_minutes))
                <= 2.00 then 5
            else 6
        end as arrival_type
    from joined as j
    cross join params as p
)

select * from final
order by run_id, device, bin_start, phase
