-- queue_dynamics: halting vehicles per cycle at one approach, one run per case
-- inputs: queue_lengths (queries/final/queue_lengths.sql), runs (seed, kind, share), run_arms
--   (platoon links: queries/intermediate/run_arms.sql)
-- grain: one row per (run, cycle) at the chosen approach
-- units: vehicles; s
-- outputs: run_id, tls, approach, cycle, cycle_start_s (s), green_end_s (s), cycle_end_s (s),
--   max_halting_veh (veh), mean_halting_veh (veh), min_halting_veh (veh), residual_veh (veh),
--   clears, uncleared_streak (cycles), n_samples, kind, share (0-1)
-- notes: variable approach; without it the bottleneck approach, the one with the longest run
--   of cycles whose green does not serve the queue (uncleared_streak), the paper's test. One
--   run per case: the study's first seed, with platoons on the base links (run_arms.sql: an
--   explicit edge list counts as base) or none.
with
q as (select * from queue_lengths),

worst as (
    select approach
    from q
    group by approach
    order by max(uncleared_streak) desc, max(max_halting_veh) desc, approach
    limit 1
),

final as (
    select q.*, r.kind, r.share
    from q
    inner join runs as r using (run_id)
    inner join run_arms as a using (run_id)
    where
        q.approach = coalesce(cast(getvariable('approach') as varchar),
            (select approach from worst))
        and r.seed = (select min(seed) from runs where simulator = 'sumo')
        and a.links in ('base', 'none')
)

select * from final
order by kind, share, run_id, cycle_start_s
