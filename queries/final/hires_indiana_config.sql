-- hires_indiana_config: every run's detector configuration in the atspm package's columns
-- inputs: detector_config (the view of queries/intermediate/detector_config.sql),
--   hires_events (the view of queries/intermediate/hires_events.sql: the devices)
-- grain: one row per (run_id, device, phase, detector channel)
-- units: none
-- outputs: run_id, DeviceId (integer, numbered as in hires_indiana.sql), Phase,
--   Parameter (channel), Function (Presence, Advance, Yellow_Red or stop bar count)
-- notes: see docs/atspm.md. An imported log's own Function word where it has one; else
--   stop_bar_presence -> Presence, advance_count -> Advance, stop_bar_count -> Yellow_Red
--   (a simulation's stop-bar counters are its yellow-red detectors, as in
--   yellow_red_actuations.sql).
with
devices as (
    select
        run_id,
        device,
        coalesce(
            try_cast(device as bigint),
            dense_rank() over (partition by run_id order by device)
        ) as device_number
    from (select distinct run_id, device from hires_events)
),

final as (
    select distinct
        c.run_id,
        d.device_number as "DeviceId",
        c.phase as "Phase",
        c.channel as "Parameter",
        case
            when c.label in ('Presence', 'Advance', 'Yellow_Red', 'stop bar count')
                then c.label
            when c.function = 'stop_bar_presence' then 'Presence'
            when c.function = 'advance_count' then 'Advance'
            else 'Yellow_Red'
        end as "Function"
    from detector_config as c
    inner join devices as d on c.run_id = d.run_id and c.device = d.device
)

select * from final
order by run_id, "DeviceId", "Phase", "Parameter"
