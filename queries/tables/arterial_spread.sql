-- arterial_spread: the seed-to-seed spread of all vehicles' mean travel time per case and route
-- inputs: travel_time_spread (queries/final/travel_time_spread.sql)
-- grain: one row per case x route group (class 'all')
-- units: seconds; share in percent
-- outputs: scenario, model, case_id, kind, share_pct (%), links, platoon_edges, route, class,
--   n_runs, mean_s (s), sd_s (s), min_s (s), max_s (s), mean_delay_s (s), seeds
with
final as (
    select * from travel_time_spread where class = 'all'
)

select * from final
order by scenario, model, kind, share_pct, links, case_id, route
