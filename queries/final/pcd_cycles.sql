-- pcd_cycles: the cycles of a Purdue Coordination Diagram: from one begin red to the next
-- inputs: hires_cycles (the view of queries/intermediate/hires_cycles.sql)
-- grain: one row per (run_id, device, phase, cycle) with a next begin red clearance
-- units: seconds (the run's clock and offsets within the cycle)
-- outputs: run_id, device, phase, cycle, cycle_start_s (s, the begin red clearance, 10),
--   cycle_start (timestamp), green_offset_s (s, the next begin green, 1), yellow_offset_s
--   (s, the begin yellow after it, 8), cycle_length_s (s, to the next begin red clearance)
-- notes: see docs/atspm.md. As UDOT's PCD, a cycle starts at the change to red (begin red
--   clearance), so that the green band sits in the upper part of each cycle.
with
reds as (
    select
        run_id,
        device,
        phase,
        cycle,
        red_clearance_start_s as cycle_start_s,
        green_start + to_microseconds(
            cast(round((red_clearance_start_s - green_start_s) * 1e6) as bigint)
        ) as cycle_start,
        next_green_s,
        lead(yellow_start_s) over w as next_yellow_s,
        lead(red_clearance_start_s) over w as next_red_s
    from hires_cycles
    where red_clearance_start_s is not null
    window w as (partition by run_id, device, phase order by cycle)
),

final as (
    select
        run_id,
        device,
        phase,
        cycle,
        cycle_start_s,
        cycle_start,
        next_green_s - cycle_start_s as green_offset_s,
        next_yellow_s - cycle_start_s as yellow_offset_s,
        next_red_s - cycle_start_s as cycle_length_s
    from reds
    where next_red_s is not null and next_green_s is not null and next_yellow_s is not null
        and next_green_s <= next_yellow_s and next_yellow_s <= next_red_s
)

select * from final
order by run_id, device, phase, cycle
