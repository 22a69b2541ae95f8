-- pcd: the summary a Purdue Coordination Diagram's title shows: arrivals and % on green
-- inputs: pcd_arrivals (the view of queries/final/pcd_arrivals.sql), pcd_cycles (the view
--   of queries/final/pcd_cycles.sql)
-- grain: one row per (run_id, device, phase) with a cycle
-- units: counts, ratio 0-1, timestamps
-- outputs: run_id, device, phase, n_cycles, first_cycle_start (timestamp), last_cycle_end
--   (timestamp), arrivals (count), arrivals_on_green (count), percent_aog (ratio 0-1, null
--   without arrivals)
-- notes: see docs/atspm.md. Over the arrivals inside the diagram's cycles.
with
cycles as (
    select
        run_id, device, phase, count(*) as n_cycles, min(cycle_start) as first_cycle_start,
        max(cycle_start + to_microseconds(cast(round(cycle_length_s * 1e6) as bigint)))
            as last_cycle_end
    from pcd_cycles
    group by run_id, device, phase
),

counts as (
    select run_id, device, phase, count(*) as arrivals,
        count(*) filter (where on_green) as arrivals_on_green
    from pcd_arrivals
    group by run_id, device, phase
),

final as (
    select
        y.run_id,
        y.device,
        y.phase,
        y.n_cycles,
        y.first_cycle_start,
        y.last_cycle_end,
        coalesce(c.arrivals, 0) as arrivals,
        coalesce(c.arrivals_on_green, 0) as arrivals_on_green,
        c.arrivals_on_green / nullif(c.arrivals, 0) as percent_aog
    from cycles as y
    left join counts as c
        on y.run_id = c.run_id and y.device = c.device and y.phase = c.phase
)

select * from final
order by run_id, device, phase
