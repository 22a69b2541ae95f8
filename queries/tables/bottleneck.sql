-- bottleneck: the signalized approaches whose green does not always serve the queue (SUMO)
-- inputs: queue_lengths (queries/final/queue_lengths.sql), run_arms (kind, share, links:
--   queries/intermediate/run_arms.sql)
-- grain: one row per arm (kind, share, platoon links) x signal x approach that fails to clear
--   in at least one cycle
-- units: share in percent; cycles; vehicles
-- outputs: kind, share_pct (%), links (base, extra, none, or the explicit edge list standing
--   for base), tls, approach, runs, cycles, share_cleared (0-1), longest_uncleared_streak
--   (cycles), max_halting_veh (veh)
-- notes: the paper's bottleneck test (section 6): an approach whose cycles do not all clear.
with
final as (
    select
        a.kind,
        a.share_pct,
        coalesce(a.platoon_edges, a.links) as links,
        q.tls,
        q.approach,
        count(distinct q.run_id) as runs,
        count(*) as cycles,
        avg(case when q.clears then 1.0 else 0.0 end) as share_cleared,
        max(q.uncleared_streak) as longest_uncleared_streak,
        max(q.max_halting_veh) as max_halting_veh
    from queue_lengths as q
    inner join run_arms as a using (run_id)
    group by all
    having avg(case when q.clears then 1.0 else 0.0 end) < 1
)

select * from final
order by kind, share_pct, links, share_cleared
