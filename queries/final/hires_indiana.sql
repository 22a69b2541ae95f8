-- hires_indiana: every run's controller log in the columns other ATSPM software reads
-- inputs: hires_events (the view of queries/intermediate/hires_events.sql)
-- grain: one row per controller event of a run
-- units: timestamps at the millisecond
-- outputs: run_id, TimeStamp (timestamp, rounded to the millisecond), DeviceId (integer),
--   EventId (Indiana code), Parameter
-- notes: see docs/atspm.md. For `acclab sql "select * exclude (run_id) from hires_indiana
--   where run_id = '..'" --out events.parquet` (the atspm package, UDOT's ATSPM). DeviceId:
--   the device id where it is an integer (an imported log), else its rank among the run's
--   devices in name order (SUMO's tls ids; micro's signal_1, signal_2).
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
    select
        h.run_id,
        date_trunc('millisecond', h.timestamp + interval 500 microsecond) as "TimeStamp",
        d.device_number as "DeviceId",
        h.event_id as "EventId",
        h.parameter as "Parameter"
    from hires_events as h
    inner join devices as d on h.run_id = d.run_id and h.device = d.device
)

select * from final
order by run_id, "DeviceId", "TimeStamp", "EventId", "Parameter"
