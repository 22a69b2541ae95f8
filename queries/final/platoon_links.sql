-- platoon_links: mean travel time with platooning on the base ("P") versus the extra ("(P)")
--   links, laid out as the paper's Table 7
-- inputs: route_platoon_links (the same cells for every route group and class:
--   queries/final/route_platoon_links.sql)
-- grain: one row per scenario x car-following model x context x CACC share x vehicle class
--   (ordinary, cacc, all); context_id is the configuration less the axes (seed, share, kind,
--   platoon_links), so other configurations are rows of their own, never averaged in
-- units: seconds; share in percent; counts in runs
-- outputs: scenario, model, context_id, share_pct (%), class, a_base_s (s), a_extra_s (s),
--   b_base_s (s), b_extra_s (s), a_base_delay_s (s), a_extra_delay_s (s), b_base_delay_s (s),
--   b_extra_delay_s (s), n_runs_base, n_runs_extra
-- notes: the paper's layout of route_platoon_links.sql, for scenarios whose routes are
--   labelled A and B: its cells for routes A and B side by side, classes ordinary, cacc and
--   all. Travel time and insertion delay as in travel_times.sql (arrive minus insertion;
--   insertion minus scheduled depart); per run the mean over arrived vehicles, then the mean
--   over runs (seeds). Runs whose platoon links are an explicit edge list stand in the base
--   columns (run_arms.sql). n_runs_* is the larger of the two routes' run counts.
with
cells as (
    select *
    from route_platoon_links
    where route in ('A', 'B') and class in ('ordinary', 'cacc', 'all')
),

final as (
    select
        scenario,
        model,
        context_id,
        share_pct,
        class,
        max(base_s) filter (where route = 'A') as a_base_s,
        max(extra_s) filter (where route = 'A') as a_extra_s,
        max(base_s) filter (where route = 'B') as b_base_s,
        max(extra_s) filter (where route = 'B') as b_extra_s,
        max(base_delay_s) filter (where route = 'A') as a_base_delay_s,
        max(extra_delay_s) filter (where route = 'A') as a_extra_delay_s,
        max(base_delay_s) filter (where route = 'B') as b_base_delay_s,
        max(extra_delay_s) filter (where route = 'B') as b_extra_delay_s,
        max(n_runs_base) as n_runs_base,
        max(n_runs_extra) as n_runs_extra
    from cells
    group by scenario, model, context_id, share_pct, class
)

select * from final
order by
    scenario,
    model,
    context_id,
    share_pct,
    case class when 'ordinary' then 0 when 'cacc' then 1 else 2 end
