-- splits: each phase's split per cycle: green, yellow and red clearance, measured from the log
-- inputs: hires_cycles (the view of queries/intermediate/hires_cycles.sql)
-- grain: one row per complete cycle (run_id, device, phase, cycle)
-- units: seconds
-- outputs: run_id, device, phase, cycle, green_start (timestamp), green_s (s), yellow_s (s),
--   red_clearance_s (s), split_s (s, green + yellow + red clearance), red_s (s),
--   cycle_length_s (s)
-- notes: see docs/atspm.md. From begin green (1), begin yellow (8), begin red clearance
--   (10), end red clearance (11) and the next begin green; atspm's splits table instead
--   averages the split a MAXTIME controller reports (events 300-317).
with
final as (
    select
        run_id,
        device,
        phase,
        cycle,
        green_start,
        green_s,
        yellow_s,
        red_clearance_s,
        green_s + yellow_s + red_clearance_s as split_s,
        red_s,
        cycle_length_s
    from hires_cycles
    where complete
)

select * from final
order by run_id, device, phase, cycle
