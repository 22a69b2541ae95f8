-- detector_config: every detector of a controller log: device, channel, phase, function
-- inputs: events (kind 'detector_config'; kind 'detector' of micro and macro runs), runs
-- grain: one row per (run_id, device, detector, phase)
-- units: metres
-- outputs: run_id, device, detector (the events' source), channel (Indiana detector number),
--   phase, function (stop_bar_presence, stop_bar_count or advance_count), label (the
--   configuration's own Function for an imported log: Presence, Advance, Yellow_Red, stop
--   bar count; else the function), lane, distance_m (m upstream of the stop bar, null
--   when unknown)
-- materialized: per connection
-- notes: see docs/atspm.md.
--   imported logs and SUMO runs: one 'detector_config' event per detector and phase at the
--   run's start, detail 'device=..;channel=..;phase=..;function=..;lane=..;distance_m=..'
--   (imported logs add 'label='). Micro and macro runs: the detectors at the first signal
--   (discharge_signal, 'signal_1') are stop-bar count detectors of that device's one phase,
--   2, numbered 1, 2, .. in the order of their ids.
-- tunables: discharge_signal ('signal_1')
with
params as (
    select cast(coalesce(getvariable('discharge_signal'), 'signal_1') as varchar) as main_signal
),

configured as (
    select
        run_id,
        source as detector,
        url_decode(regexp_extract(detail, '(^|;)device=([^;]*)', 2)) as device,
        try_cast(regexp_extract(detail, '(^|;)channel=([^;]*)', 2) as integer) as channel,
        try_cast(regexp_extract(detail, '(^|;)phase=([^;]*)', 2) as integer) as phase,
        regexp_extract(detail, '(^|;)function=([^;]*)', 2) as function,
        nullif(url_decode(regexp_extract(detail, '(^|;)label=([^;]*)', 2)), '') as label,
        nullif(url_decode(regexp_extract(detail, '(^|;)lane=([^;]*)', 2)), '') as lane,
        try_cast(regexp_extract(detail, '(^|;)distance_m=([^;]*)', 2) as double) as distance_m
    from events
    where kind = 'detector_config'
),

derived as (
    -- micro and macro: the first signal's detectors as stop-bar counters of phase 2
    select
        d.run_id,
        d.detector,
        p.main_signal as device,
        cast(dense_rank() over (partition by d.run_id order by d.detector) as integer)
            as channel,
        2 as phase,
        'stop_bar_count' as function,
        cast(null as varchar) as label,
        cast(null as varchar) as lane,
        cast(null as double) as distance_m
    from (
        select distinct e.run_id, e.source as detector
        from events as e
        inner join runs as r on e.run_id = r.run_id
        where e.kind = 'detector' and r.simulator in ('micro', 'macro')
    ) as d
    cross join params as p
),

final as (
    select
        run_id,
        device,
        detector,
        channel,
        phase,
        function,
        coalesce(label, function) as label,
        lane,
        distance_m
    from (
        select * from configured
        union all
        select * from derived
    )
)

select * from final
order by run_id, device, channel, phase, detector
