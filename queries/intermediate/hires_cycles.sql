-- hires_cycles: each phase's cycles from a controller log: green, yellow, red clearance, red
-- inputs: hires_events (the view of queries/intermediate/hires_events.sql)
-- grain: one row per (run_id, device, phase, cycle); a cycle runs from a begin green (1) to
--   the next begin green of the same phase
-- units: seconds (t_s, the run's clock), timestamps
-- outputs: run_id, device, phase, cycle (1-based), green_start_s (s), yellow_start_s (s),
--   red_clearance_start_s (s), red_start_s (s), next_green_s (s, null for the last),
--   green_start (timestamp), green_s (s), yellow_s (s), red_clearance_s (s), red_s (s),
--   cycle_length_s (s), complete (one 8, 10 and 11 each, in that order, and a next green)
-- materialized: per connection
-- notes: see docs/atspm.md. Events before a phase's first begin green belong to no cycle.
--   Of several 8, 10 or 11 in one cycle the first counts (then complete is false).
with
phase_events as (
    select run_id, device, parameter as phase, t_s, timestamp, event_id
    from hires_events
    where event_id between 10 and 11 or event_id = 1 or event_id = 8
),

numbered as (
    select
        *,
        sum(case when event_id = 1 then 1 else 0 end) over (
            partition by run_id, device, phase order by t_s, event_id
            rows between unbounded preceding and current row
        ) as cycle
    from phase_events
),

cycles as (
    select
        run_id,
        device,
        phase,
        cycle,
        min(t_s) filter (where event_id = 1) as green_start_s,
        min(timestamp) filter (where event_id = 1) as green_start,
        min(t_s) filter (where event_id = 8) as yellow_start_s,
        min(t_s) filter (where event_id = 10) as red_clearance_start_s,
        min(t_s) filter (where event_id = 11) as red_start_s,
        count(*) filter (where event_id = 8) as n_yellow,
        count(*) filter (where event_id = 10) as n_red_clearance,
        count(*) filter (where event_id = 11) as n_red
    from numbered
    where cycle > 0
    group by run_id, device, phase, cycle
),

with_next as (
    select
        *,
        lead(green_start_s) over (partition by run_id, device, phase order by cycle)
            as next_green_s
    from cycles
),

final as (
    select
        run_id,
        device,
        phase,
        cycle,
        green_start_s,
        yellow_start_s,
        red_clearance_start_s,
        red_start_s,
        next_green_s,
        green_start,
        yellow_start_s - green_start_s as green_s,
        red_clearance_start_s - yellow_start_s as yellow_s,
        red_start_s - red_clearance_start_s as red_clearance_s,
        next_green_s - red_start_s as red_s,
        next_green_s - green_start_s as cycle_length_s,
        coalesce(
            n_yellow = 1 and n_red_clearance = 1 and n_red = 1 and next_green_s is not null
            and green_start_s <= yellow_start_s and yellow_start_s <= red_clearance_start_s
            and red_clearance_start_s <= red_start_s and red_start_s <= next_green_s,
            false
        ) as complete
    from with_next
)

select * from final
order by run_id, device, phase, cycle
