-- arterial_signal_performance: a SUMO study in practitioners' terms: split failures per hour
--   and arrivals on green at every signal and phase, by arm and share
-- inputs: signal_performance (queries/final/signal_performance.sql), run_arms (arm, share,
--   links: queries/intermediate/run_arms.sql)
-- grain: one row per (arm, share, signal, phase) of the study's cases
-- units: per hour; ratio 0-1; share in percent
-- outputs: arm, share_pct (%), links, device, phase, n_runs, n_cycles, split_failures,
--   split_failures_per_hour (1/h), sd_split_failures_per_hour (1/h), arrivals,
--   percent_aog (0-1), platoon_ratio
-- notes: signal_performance is per case (one configuration over its seeds); this names the
--   case by its arm. Phases are the signal groups of the SUMO program (docs/atspm.md).
with
case_arms as (
    select distinct case_id, arm, share_pct, coalesce(platoon_edges, links) as links
    from run_arms
),

final as (
    select
        a.arm,
        a.share_pct,
        a.links,
        p.device,
        p.phase,
        p.n_runs,
        p.n_cycles,
        p.split_failures,
        p.split_failures_per_hour,
        p.sd_split_failures_per_hour,
        p.arrivals,
        p.percent_aog,
        p.platoon_ratio
    from signal_performance as p
    inner join case_arms as a on p.case_id = a.case_id
)

select * from final
order by device, phase, arm, share_pct
