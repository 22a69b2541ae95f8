-- paired_summary: the same-seed differences of the SUMO study grouped, one row per contrast
-- inputs: paired_travel_times (queries/final/paired_travel_times.sql: one difference per
--   comparison, share, route, class and seed)
-- grain: one row per (comparison, context_id, share_pct, share_a_pct, route, class)
-- units: seconds; share in percent; seeds
-- outputs: comparison (those of paired_travel_times, and cacc_vs_acc_change,
--   cacc_step_change), context_id, share_pct (%, arm b's share), share_a_pct (%, arm a's;
--   for a _change row the lower share), route (the route group of route_trips.sql: A, B,
--   an O-D or 'all'), class (all, ordinary, equipped, vclass:..., vtype:..., or the arm of
--   equipped_vs_ordinary), n_seeds, mean_a_s (s), mean_b_s (s), mean_diff_s (s,
--   mean of b_s - a_s over the seeds), sd_diff_s (s, sample sd of the differences; null with
--   one seed), seeds (the seeds, ascending), diffs_s (s, the differences in the order of
--   seeds)
-- notes: the input of pipeline/analysis/paired.py, which adds the intervals, power and
--   verdicts (pipeline/analysis/stats.py) to these groups. Two second-order comparisons pair
--   the differences of one seed at consecutive shares of the study: cacc_vs_acc_change is
--   (CACC - ACC at share_pct) minus (CACC - ACC at share_a_pct), the change of CACC's gain
--   over ACC from the lower share; cacc_step_change is (the step to share_pct) minus (the
--   step to share_a_pct) of cacc_step, the change of the improvement per step; in both a_s
--   is the lower share's difference and b_s this share's. share_a_pct is the next lower
--   share the seed has (a seed missing at one share pairs across it, in a group of its own).
with
differences as (
    select comparison, context_id, share_pct, share_a_pct, route, class, seed, a_s, b_s, diff_s
    from paired_travel_times
),

consecutive as (
    -- each seed's difference beside the same seed's at the next lower share
    select
        comparison || '_change' as comparison,
        context_id,
        share_pct,
        lag(share_pct) over seed_shares as share_a_pct,
        route,
        class,
        seed,
        lag(diff_s) over seed_shares as a_s,
        diff_s as b_s
    from differences
    where comparison in ('cacc_vs_acc', 'cacc_step')
    window seed_shares as (
        partition by comparison, context_id, route, class, seed order by share_pct
    )
),

changes as (
    select
        comparison, context_id, share_pct, share_a_pct, route, class, seed, a_s, b_s,
        b_s - a_s as diff_s
    from consecutive
    where a_s is not null
),

all_differences as (
    select * from differences
    union all
    select * from changes
),

final as (
    select
        comparison,
        context_id,
        share_pct,
        share_a_pct,
        route,
        class,
        count(*) as n_seeds,
        avg(a_s) as mean_a_s,
        avg(b_s) as mean_b_s,
        avg(diff_s) as mean_diff_s,
        stddev_samp(diff_s) as sd_diff_s,
        list(seed order by seed) as seeds,
        list(diff_s order by seed) as diffs_s
    from all_differences
    group by comparison, context_id, share_pct, share_a_pct, route, class
)

select * from final
order by comparison, context_id, share_pct, share_a_pct, route, class
