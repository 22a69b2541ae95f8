-- signal_performance: split failures per hour and arrivals on green at each signal and phase
-- inputs: split_failures (the view of queries/final/split_failures.sql), arrivals_on_green
--   (the view of queries/final/arrivals_on_green.sql), runs
-- grain: one row per (case_id, device, phase): a configuration's runs (seeds) together
-- units: counts, per hour, ratio 0-1
-- outputs: case_id, simulator, scenario, kind, share, device, phase, n_runs, hours (h, the
--   runs' durations summed), n_cycles, split_failures, split_failures_per_hour (1/h),
--   sd_split_failures_per_hour (1/h, over the runs), arrivals, arrivals_on_green,
--   percent_aog (ratio 0-1, pooled over the runs), platoon_ratio (pooled: percent_aog /
--   green time share of the runs' bins)
-- notes: see docs/atspm.md. The practitioners' summary of a study: per run, split
--   failures over its duration (an imported log: its span) and arrivals on green over its
--   bins; per case the mean over runs (split failures per hour) and the pooled shares.
--   A phase without stop-bar presence detectors has no split failures (0 cycles), one
--   without advance detectors no arrivals.
-- tunables: atspm_bin_minutes (15)
with
params as (
    select cast(coalesce(getvariable('atspm_bin_minutes'), 15) as integer) as bin_minutes
),

run_hours as (
    select run_id, case_id, simulator, scenario, kind, share, duration_s / 3600.0 as hours
    from runs
),

failures as (
    select run_id, device, phase, count(*) as n_cycles,
        count(*) filter (where split_failure) as split_failures
    from split_failures
    group by run_id, device, phase
),

arrivals as (
    select run_id, device, phase, sum(arrivals) as arrivals,
        sum(arrivals_on_green) as arrivals_on_green, sum(green_s) as green_s,
        count(*) as n_bins
    from arrivals_on_green
    group by run_id, device, phase
),

per_run as (
    select
        coalesce(f.run_id, a.run_id) as run_id,
        coalesce(f.device, a.device) as device,
        coalesce(f.phase, a.phase) as phase,
        coalesce(f.n_cycles, 0) as n_cycles,
        coalesce(f.split_failures, 0) as split_failures,
        coalesce(a.arrivals, 0) as arrivals,
        coalesce(a.arrivals_on_green, 0) as arrivals_on_green,
        a.green_s,
        a.n_bins
    from failures as f
    full outer join arrivals as a
        on f.run_id = a.run_id and f.device = a.device and f.phase = a.phase
),

by_case as (
    select
        r.case_id,
        any_value(r.simulator) as simulator,
        any_value(r.scenario) as scenario,
        any_value(r.kind) as kind,
        any_value(r.share) as share,
        p.device,
        p.phase,
        count(*) as n_runs,
        sum(r.hours) as hours,
        sum(p.n_cycles) as n_cycles,
        sum(p.split_failures) as split_failures,
        avg(p.split_failures / nullif(r.hours, 0)) as split_failures_per_hour,
        stddev_samp(p.split_failures / nullif(r.hours, 0)) as sd_split_failures_per_hour,
        sum(p.arrivals) as arrivals,
        sum(p.arrivals_on_green) as arrivals_on_green,
        sum(p.green_s) as green_s,
        sum(p.n_bins) as n_bins
    from per_run as p
    inner join run_hours as r on p.run_id = r.run_id
    group by r.case_id, p.device, p.phase
),

final as (
    select
        case_id,
        simulator,
        scenario,
        kind,
        share,
        device,
        phase,
        n_runs,
        hours,
        n_cycles,
        split_failures,
        split_failures_per_hour,
        sd_split_failures_per_hour,
        arrivals,
        arrivals_on_green,
        arrivals_on_green / nullif(arrivals, 0) as percent_aog,
        (arrivals_on_green / nullif(arrivals, 0))
            / nullif(green_s / (n_bins * 60.0 * p.bin_minutes), 0) as platoon_ratio
    from by_case
    cross join params as p
)

select * from final
order by simulator, scenario, kind, share, case_id, device, phase
