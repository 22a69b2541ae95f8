-- compare: two run selections side by side, per metric: means, difference, Welch 95 % CI
-- inputs: run_metrics (side 'a' or 'b', run_id, source, metric, key, value: the per-run
--   outputs of saturation, throughput, safety and run_travel_times in long form, registered
--   by pipeline.analysis.compare.compare_runs; not a catalog view: run it through
--   compare_runs, not on the bare catalog)
-- grain: one row per (source, metric, key)
-- units: those of each metric (named in the metric); ci95 in the same unit
-- outputs: source, metric, key, n_a, mean_a, sd_a, n_b, mean_b, sd_b, diff (mean_b - mean_a),
--   rel_diff (diff / |mean_a|), se_diff, welch_df, t_crit, ci95_low, ci95_high, significant
-- notes: see docs/analytics.md.
--   each run counts once per metric and key (replicates are the
--   sample); null and non-finite values are left out. Welch's t: se = sqrt(sd_a^2/n_a +
--   sd_b^2/n_b), Welch-Satterthwaite degrees of freedom; the 97.5 % t quantile is interpolated
--   linearly in 1/df in the table below (within 0.7 % of the exact value for df >= 1). The CI
--   needs two runs on each side; with zero spread on both sides it collapses to the difference.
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

welch as (
    select
        *,
        mean_b - mean_a as diff,
        case when n_a >= 2 and n_b >= 2 then sqrt(sd_a ^ 2 / n_a + sd_b ^ 2 / n_b) end as se_diff,
        case
            when n_a >= 2 and n_b >= 2 and (sd_a > 0 or sd_b > 0)
                then (sd_a ^ 2 / n_a + sd_b ^ 2 / n_b) ^ 2
                / ((sd_a ^ 2 / n_a) ^ 2 / (n_a - 1) + (sd_b ^ 2 / n_b) ^ 2 / (n_b - 1))
        end as welch_df
    from paired
),

t_table as (
    select
        cast(df as double) as df,
        cast(t_975 as double) as t_975,
        1.0 / cast(df as double) as inv_df
    from (
        values
            (1.0, 12.706205), (1.1, 10.276801), (1.2, 8.648827), (1.3, 7.500529),
            (1.4, 6.657003), (1.5, 6.016663), (1.6, 5.517245), (1.7, 5.118839), (1.8, 4.794881),
            (1.9, 4.527118), (2.0, 4.302653), (2.1, 4.112153), (2.2, 3.948721), (2.3, 3.807163),
            (2.4, 3.683504), (2.5, 3.574655), (2.6, 3.478182), (2.7, 3.392148), (2.8, 3.314991),
            (2.9, 3.245438), (3.0, 3.182446), (3.1, 3.125151), (3.2, 3.072829), (3.3, 3.024874),
            (3.4, 2.980774), (3.5, 2.940089), (3.6, 2.902445), (3.7, 2.867521), (3.8, 2.835036),
            (3.9, 2.804748), (4.0, 2.776445), (4.1, 2.749941), (4.2, 2.725073), (4.3, 2.701695),
            (4.4, 2.679679), (4.5, 2.658912), (4.6, 2.639292), (4.7, 2.620726), (4.8, 2.603134),
            (4.9, 2.586441), (5.0, 2.570582), (5.5, 2.501859), (6.0, 2.446912), (6.5, 2.402002),
            (7.0, 2.364624), (7.5, 2.333040), (8.0, 2.306004), (8.5, 2.282605), (9.0, 2.262157),
            (9.5, 2.244137), (10.0, 2.228139), (11.0, 2.200985), (12.0, 2.178813),
            (13.0, 2.160369), (14.0, 2.144787), (15.0, 2.131450), (16.0, 2.119905),
            (17.0, 2.109816), (18.0, 2.100922), (19.0, 2.093024), (20.0, 2.085963),
            (21.0, 2.079614), (22.0, 2.073873), (23.0, 2.068658), (24.0, 2.063899),
            (25.0, 2.059539), (26.0, 2.055529), (27.0, 2.051831), (28.0, 2.048407),
            (29.0, 2.045230), (30.0, 2.042272), (35.0, 2.030108), (40.0, 2.021075),
            (45.0, 2.014103), (50.0, 2.008559), (60.0, 2.000298), (70.0, 1.994437),
            (80.0, 1.990063), (90.0, 1.986675), (100.0, 1.983972), (120.0, 1.979930),
            (150.0, 1.975905), (200.0, 1.971896), (300.0, 1.967903), (500.0, 1.964720),
            (1000.0, 1.962339),
            ('infinity'::double, 1.959964)
    ) as t (df, t_975)
),

t_brackets as (
    select
        w.source,
        w.metric,
        w.key,
        1.0 / greatest(w.welch_df, 1.0) as inv_df,
        min(t.inv_df) filter (where t.inv_df >= 1.0 / greatest(w.welch_df, 1.0)) as inv_hi,
        max(t.inv_df) filter (where t.inv_df <= 1.0 / greatest(w.welch_df, 1.0)) as inv_lo
    from welch as w
    cross join t_table as t
    where w.welch_df is not null
    group by w.source, w.metric, w.key, w.welch_df
),

t_crit as (
    select
        b.source,
        b.metric,
        b.key,
        case
            when b.inv_hi = b.inv_lo then lo.t_975
            else lo.t_975 + (hi.t_975 - lo.t_975) * (b.inv_df - b.inv_lo) / (b.inv_hi - b.inv_lo)
        end as t_crit
    from t_brackets as b
    inner join t_table as lo on b.inv_lo = lo.inv_df
    inner join t_table as hi on b.inv_hi = hi.inv_df
),

with_ci as (
    select
        w.source,
        w.metric,
        w.key,
        w.n_a,
        w.mean_a,
        w.sd_a,
        w.n_b,
        w.mean_b,
        w.sd_b,
        w.diff,
        case when w.mean_a <> 0 then w.diff / abs(w.mean_a) end as rel_diff,
        w.se_diff,
        w.welch_df,
        c.t_crit,
        case
            when w.se_diff = 0 then w.diff else w.diff - c.t_crit * w.se_diff
        end as ci95_low,
        case
            when w.se_diff = 0 then w.diff else w.diff + c.t_crit * w.se_diff
        end as ci95_high
    from welch as w
    left join t_crit as c on w.source = c.source and w.metric = c.metric and w.key = c.key
),

final as (
    select
        *,
        case when ci95_low is not null then ci95_low > 0 or ci95_high < 0 end as significant
    from with_ci
)

select * from final
order by source, metric, key
