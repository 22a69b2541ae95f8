-- actuations: detector actuations (on events, 82) per detector in time bins (15 minutes)
-- inputs: hires_events (the view of queries/intermediate/hires_events.sql)
-- grain: one row per (run_id, device, detector channel, bin) with at least one actuation
-- units: counts per bin; bin_start is a timestamp (the log's clock)
-- outputs: run_id, device, bin_start (timestamp), detector (channel), actuations (count)
-- notes: see docs/atspm.md. ATSPM's detector volumes: every 82 of the log, configured or
--   not; a bin without actuations has no row (atspm's fill_in_missing = false).
-- tunables: atspm_bin_minutes (15)
with
params as (
    select cast(coalesce(getvariable('atspm_bin_minutes'), 15) as integer) as bin_minutes
),

final as (
    select
        h.run_id,
        h.device,
        time_bucket(to_minutes(p.bin_minutes), h.timestamp) as bin_start,
        h.parameter as detector,
        count(*) as actuations
    from hires_events as h
    cross join params as p
    where h.event_id = 82
    group by all
)

select * from final
order by run_id, device, bin_start, detector
