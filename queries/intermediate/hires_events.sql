-- hires_events: every run's controller log in the Indiana enumeration (device, time, code)
-- inputs: events (kinds phase, phase_end, detector_on, detector_off, controller; signal and
--   detector of micro and macro runs), detector_config (the view of
--   queries/intermediate/detector_config.sql), runs (simulator, scenario), run_origins (the
--   view of queries/intermediate/run_origins.sql: the log's origin)
-- grain: one row per controller event of a run
-- units: t_s seconds of the run's clock; timestamp = the log's origin + t_s
-- outputs: run_id, device, t_s (s), timestamp (origin + t_s; the origin is the imported
--   log's midnight, 1970-01-01 for simulated runs), event_id (Indiana code), parameter
--   (phase for phase events, detector channel for 81/82, the logged one for the rest),
--   source (the events' source: the device, or the detector id for 81/82)
-- materialized: per connection
-- notes: see docs/atspm.md.
--   phase: green 1, yellow 8, red_clearance 10, red 11; phase_end: gap_out 4, max_out 5,
--   force_off 6; detector_on 82, detector_off 81 (channel and device from detector_config;
--   an imported log's detector missing there keeps its channel, the source, and the run's
--   device); controller: 'event_id=' and 'parameter=' of its detail.
--   micro and macro: each signal is one device with one phase, 2; a change to green is 1, to
--   yellow 8, to red 10 and 11 at the same instant (after a green without yellow also 8);
--   each crossing of a detector at the first signal is 82 and 81 at the same instant
--   (a count detector: no occupancy).
with
origins as (
    select r.run_id, r.simulator, r.scenario, o.origin
    from runs as r
    inner join run_origins as o on r.run_id = o.run_id
),

configured as (
    -- the simulators' detectors (an imported log's detector is its channel on its device:
    -- the defaults below), so that a field log's events skip the join
    select distinct c.run_id, c.detector, c.device, c.channel
    from detector_config as c
    inner join origins as o on c.run_id = o.run_id
    where o.simulator <> 'hires'
),

stored as (
    -- imported logs and SUMO: the kinds of the controller view, in one scan
    select
        e.run_id,
        case when e.kind in ('detector_on', 'detector_off')
            then coalesce(c.device, case when o.simulator = 'hires' then o.scenario end)
            else e.source
        end as device,
        e.t as t_s,
        case e.kind
            when 'detector_on' then 82
            when 'detector_off' then 81
            when 'phase' then
                case regexp_extract(e.detail, '(^|;)state=([^;]*)', 2)
                    when 'green' then 1
                    when 'yellow' then 8
                    when 'red_clearance' then 10
                    when 'red' then 11
                end
            when 'phase_end' then
                case regexp_extract(e.detail, '(^|;)reason=([^;]*)', 2)
                    when 'gap_out' then 4
                    when 'max_out' then 5
                    when 'force_off' then 6
                end
            else try_cast(regexp_extract(e.detail, '(^|;)event_id=([^;]*)', 2) as integer)
        end as event_id,
        case e.kind
            when 'detector_on' then coalesce(c.channel, try_cast(e.source as integer))
            when 'detector_off' then coalesce(c.channel, try_cast(e.source as integer))
            when 'controller'
                then try_cast(regexp_extract(e.detail, '(^|;)parameter=([^;]*)', 2) as integer)
            else try_cast(regexp_extract(e.detail, '(^|;)phase=([^;]*)', 2) as integer)
        end as parameter,
        e.source
    from events as e
    inner join origins as o on e.run_id = o.run_id
    left join configured as c
        on e.run_id = c.run_id and e.source = c.detector
        and e.kind in ('detector_on', 'detector_off')
    where e.kind in ('phase', 'phase_end', 'controller', 'detector_on', 'detector_off')
),

signal_states as (
    -- micro and macro: the detail is the state ('green', 'red'); SUMO has phase events
    select
        e.run_id,
        e.source as device,
        e.t,
        case
            when regexp_matches(e.detail, '[Gg]') then 'green'
            when regexp_matches(e.detail, '[Yy]') then 'yellow'
            else 'red'
        end as state
    from events as e
    inner join origins as o on e.run_id = o.run_id
    where e.kind = 'signal' and o.simulator in ('micro', 'macro')
),

signal_changes as (
    select
        *,
        lag(state) over (partition by run_id, device order by t) as previous_state
    from signal_states
),

signal_codes as (
    select run_id, device, t as t_s, unnest(
        case
            when state = 'green' then [1]
            when state = 'yellow' then [8]
            when previous_state = 'green' then [8, 10, 11]
            else [10, 11]
        end
    ) as event_id, 2 as parameter, device as source
    from signal_changes
    where state is distinct from previous_state
),

crossings as (
    select
        e.run_id,
        c.device,
        e.t as t_s,
        unnest([82, 81]) as event_id,
        c.channel as parameter,
        e.source
    from events as e
    inner join configured as c on e.run_id = c.run_id and e.source = c.detector
    where e.kind = 'detector'
),

all_events as (
    select * from stored
    union all
    select * from signal_codes
    union all
    select * from crossings
),

final as (
    select
        a.run_id,
        a.device,
        a.t_s,
        o.origin + to_microseconds(cast(round(a.t_s * 1e6) as bigint)) as timestamp,
        a.event_id,
        a.parameter,
        a.source
    from all_events as a
    inner join origins as o on a.run_id = o.run_id
)

select * from final
order by run_id, device, t_s, event_id, parameter
