-- terminations: phase terminations (gap-out, max-out, force-off) per phase in time bins
-- inputs: hires_events (the view of queries/intermediate/hires_events.sql)
-- grain: one row per (run_id, device, bin, phase, termination) that occurred
-- units: counts per bin (15 minutes)
-- outputs: run_id, device, bin_start (timestamp), phase, termination (gap_out, max_out,
--   force_off), terminations (count)
-- notes: see docs/atspm.md. Indiana 4 / 5 / 6; atspm's terminations table.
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
        h.parameter as phase,
        case h.event_id when 4 then 'gap_out' when 5 then 'max_out' else 'force_off' end
            as termination,
        count(*) as terminations
    from hires_events as h
    cross join params as p
    where h.event_id between 4 and 6
    group by all
)

select * from final
order by run_id, device, bin_start, phase, termination
