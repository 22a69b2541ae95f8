-- approach_service: per signalized approach and case, vehicles served per green and the share
--   of greens whose queue clears, over the case's seeds
-- inputs: approach_cycles (the view of queries/intermediate/approach_cycles.sql), run_arms (the
--   view of queries/intermediate/run_arms.sql: arm, share, context)
-- grain: one row per case_id x signal x approach edge (a case: one configuration over seeds)
-- units: vehicles per green; seconds; share of greens in [0, 1]
-- outputs: scenario, context_id, case_id, arm, platoon_links (the config's value: base,
--   extra, none or an edge list), share_pct (%), tls, approach, n_runs,
--   n_greens, served_per_green_veh (veh), sd_served_per_green_veh (veh), mean_open_s (s),
--   served_per_open_hour_veh (veh/h of green + yellow), clear_share, n_greens_with_queue
-- notes: greens of every seed are pooled (each green one observation); n_runs counts the
--   case's runs with at least one green of the approach. clear_share is the share of greens
--   with queue samples (n_greens_with_queue) whose queue cleared (queue_lengths.sql: nobody
--   halting at the end of green); null when none has samples. served_per_open_hour_veh =
--   3600 x served vehicles / open seconds, the approach's discharge rate while it may go.
with
joined as (
    select a.scenario, a.context_id, a.case_id, a.arm, a.platoon_links, a.share_pct, c.*
    from approach_cycles as c
    inner join run_arms as a on a.run_id = c.run_id
),

final as (
    select
        scenario,
        context_id,
        case_id,
        arm,
        platoon_links,
        share_pct,
        tls,
        approach,
        count(distinct run_id) as n_runs,
        count(*) as n_greens,
        round(avg(served_veh), 2) as served_per_green_veh,
        round(stddev_samp(served_veh), 2) as sd_served_per_green_veh,
        round(avg(open_s), 1) as mean_open_s,
        round(3600.0 * sum(served_veh) / nullif(sum(open_s), 0), 0) as served_per_open_hour_veh,
        round(avg(case when clears then 1.0 else 0.0 end) filter (where clears is not null), 3)
            as clear_share,
        count(clears) as n_greens_with_queue
    from joined
    group by all
)

select * from final
order by scenario, context_id, share_pct, arm, case_id, tls, approach
