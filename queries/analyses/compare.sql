-- compare: two run selections side by side, per metric: n, mean and sd a side, difference
-- inputs: run_metrics (side 'a' or 'b', run_id, source, metric, key, value: the per-run
--   outputs of saturation, throughput, safety and run_travel_times in long form, registered
--   by pipeline.analysis.compare.compare_runs; not a catalog view: run it through
--   compare_runs, not on the bare catalog)
-- grain: one row per (source, metric, key)
-- units: those of each metric (named in the metric)
-- outputs: source, metric, key, n_a, mean_a, sd_a, n_b, mean_b, sd_b, diff (mean_b - mean_a),
--   rel_diff (diff / |mean_a|)
-- notes: see docs/analytics.md. Each run counts once per metric and key (replicates are the
--   sample); null and non-finite values are left out. Welch's 95 % interval of diff (se,
--   degrees of freedom, the t quantile) is added to these rows by compare_runs from the
--   statistics module (pipeline/analysis/stats.py, SciPy).
with
cleaned as (
    select side, run_id, source, metric, key, value
    from run_metrics
    where value is not null and isfinite(value)
),

per_side as (
    select
        source,
        metric,
        key,
        side,
        count(distinct run_id) as n,
        avg(value) as mean_value,
        stddev_samp(value) as sd_value
    from cleaned
    group by source, metric, key, side
),

paired as (
    select
        coalesce(a.source, b.source) as source,
        coalesce(a.metric, b.metric) as metric,
        coalesce(a.key, b.key) as key,
        coalesce(a.n, 0) as n_a,
        a.mean_value as mean_a,
        a.sd_value as sd_a,
        coalesce(b.n, 0) as n_b,
        b.mean_value as mean_b,
        b.sd_value as sd_b
    from (select * from per_side where side = 'a') as a
    full outer join (select * from per_side where side = 'b') as b
        on a.source = b.source and a.metric = b.metric and a.key = b.key
),

final as (
    select
        source,
        metric,
        key,
        n_a,
        mean_a,
        sd_a,
        n_b,
        mean_b,
        sd_b,
        mean_b - mean_a as diff,
        case when mean_a <> 0 then (mean_b - mean_a) / abs(mean_a) end as rel_diff
    from paired
)

select * from final
order by source, metric, key
