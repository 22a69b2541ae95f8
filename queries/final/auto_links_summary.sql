-- auto_links_summary: CACC with the bottleneck finder's links (an explicit edge list) minus
--   CACC with the base links, same seed, grouped per share, route and class
-- inputs: run_travel_times (the view of queries/intermediate/run_travel_times.sql: per-run
--   means), run_arms (the view of queries/intermediate/run_arms.sql: platoon_links,
--   platoon_edges, context)
-- grain: one row per context_id x share_pct x edge list x route (A, B) x vtype (all,
--   ordinary, cacc)
-- units: seconds; share in percent; seeds
-- outputs: scenario, context_id, share_pct (%), auto_edges (the edge list, comma-separated),
--   route, vtype, n_seeds, mean_base_s (s), mean_auto_s (s), mean_diff_s (s, auto minus
--   base), seeds (ascending), diffs_s (s, auto minus base, in the order of seeds)
-- notes: a pair is two CACC runs of one seed and context (the configuration less seed,
--   share, kind and links), one with platoon_links 'base' (the scenario's "P" links) and
--   one with an explicit edge list (the finder's choice, or a user's): they differ in the
--   platoon links alone. The travel time is the run mean of arrived vehicles
--   (run_travel_times.sql). pipeline/analysis adds the paired intervals.
with
arms as (
    select run_id, scenario, context_id, seed, share_pct, platoon_links, platoon_edges
    from run_arms
    where kind = 'cacc' and share_pct > 0
),

means as (
    select a.*, t.route, t.vtype, t.mean_travel_time_s as travel_s
    from run_travel_times as t
    inner join arms as a on a.run_id = t.run_id
    where t.route in ('A', 'B') and t.vtype in ('all', 'ordinary', 'cacc')
        and t.mean_travel_time_s is not null
),

pairs as (
    select
        b.scenario,
        b.context_id,
        b.share_pct,
        array_to_string(cast(json(x.platoon_edges) as varchar[]), ',') as auto_edges,
        b.route,
        b.vtype,
        b.seed,
        b.travel_s as base_s,
        x.travel_s as auto_s
    from means as b
    inner join means as x
        on
            x.context_id = b.context_id and x.share_pct = b.share_pct and x.seed = b.seed
            and x.route = b.route and x.vtype = b.vtype
    where b.platoon_links = 'base' and x.platoon_edges is not null
),

final as (
    select
        scenario,
        context_id,
        share_pct,
        auto_edges,
        route,
        vtype,
        count(*) as n_seeds,
        round(avg(base_s), 1) as mean_base_s,
        round(avg(auto_s), 1) as mean_auto_s,
        round(avg(auto_s - base_s), 1) as mean_diff_s,
        list(seed order by seed) as seeds,
        list(auto_s - base_s order by seed) as diffs_s
    from pairs
    group by all
)

select * from final
order by scenario, context_id, share_pct, auto_edges, route,
    case vtype when 'all' then 0 when 'ordinary' then 1 else 2 end
