-- cycle_length: each phase's cycle length (begin green to the next begin green) in time bins
-- inputs: hires_cycles (the view of queries/intermediate/hires_cycles.sql)
-- grain: one row per (run_id, device, phase, bin) with a cycle starting in it
-- units: seconds; bins of 15 minutes by the cycle's begin green
-- outputs: run_id, device, phase, bin_start (timestamp), n_cycles, mean_cycle_length_s (s),
--   min_cycle_length_s (s), max_cycle_length_s (s)
-- notes: see docs/atspm.md. Every cycle with a next begin green counts (also one with a
--   skipped interval).
-- tunables: atspm_bin_minutes (15)
with
params as (
    select cast(coalesce(getvariable('atspm_bin_minutes'), 15) as integer) as bin_minutes
),

final as (
    select
        c.run_id,
        c.device,
        c.phase,
        time_bucket(to_minutes(p.bin_minutes), c.green_start) as bin_start,
        count(*) as n_cycles,
        avg(c.cycle_length_s) as mean_cycle_length_s,
        min(c.cycle_length_s) as min_cycle_length_s,
        max(c.cycle_length_s) as max_cycle_length_s
    from hires_cycles as c
    cross join params as p
    where c.next_green_s is not null
    group by all
)

select * from final
order by run_id, device, phase, bin_start
