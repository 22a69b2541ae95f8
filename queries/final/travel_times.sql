-- travel_times: mean travel time per route (A, B) x vehicle class x ACC/CACC x equipped share,
--   laid out as the paper's Table 6
-- inputs: route_travel_times (the same cells for every route group and class:
--   queries/final/route_travel_times.sql)
-- grain: one row per scenario x car-following model x context x equipped share x vehicle class
--   (ordinary, equipped, all); the context (context_id) is the configuration less the table's
--   axes (seed, share, kind, platoon_links): runs of other durations, demand or vehicle
--   parameters form rows of their own and are never averaged into a cell
-- units: seconds; share in percent; runs; vehicles per run (arrived, of the class)
-- outputs: scenario, model, context_id, share_pct (%), class, a_acc_s (s), a_cacc_s (s), b_acc_s
--   (s), b_cacc_s (s), a_acc_delay_s (s), a_cacc_delay_s (s), b_acc_delay_s (s), b_cacc_delay_s
--   (s), n_runs_acc, n_runs_cacc, vehicles_per_run_a (veh), vehicles_per_run_b (veh)
-- notes: the paper's layout of route_travel_times.sql, for scenarios whose routes are
--   labelled A and B (route_trips.sql's grouping): its cells for routes A and B side by side,
--   classes ordinary, equipped and all. Travel time is arrive t minus depart t (insertion into
--   the network), as SUMO's tripinfo duration; the wait to enter the network (insertion t
--   minus the scheduled depart) is shown separately in the *_delay_s columns. Per run the
--   mean over the route's arrived vehicles of the class, then the mean over runs (seeds).
--   Vehicles that never arrive are left out (count them with the events table). A share-0
--   run has no equipped vehicle, so it fills both the ACC and the CACC columns. CACC runs
--   count only with platoon links getvariable('platoon_links') (route_travel_times.sql;
--   default 'base', and an explicit edge list counts as 'base': run_arms.sql). n_runs_* is
--   the larger of the two routes' run counts.
with
cells as (
    select *
    from route_travel_times
    where route in ('A', 'B') and class in ('ordinary', 'equipped', 'all')
),

final as (
    select
        scenario,
        model,
        context_id,
        share_pct,
        class,
        max(acc_s) filter (where route = 'A') as a_acc_s,
        max(cacc_s) filter (where route = 'A') as a_cacc_s,
        max(acc_s) filter (where route = 'B') as b_acc_s,
        max(cacc_s) filter (where route = 'B') as b_cacc_s,
        max(acc_delay_s) filter (where route = 'A') as a_acc_delay_s,
        max(cacc_delay_s) filter (where route = 'A') as a_cacc_delay_s,
        max(acc_delay_s) filter (where route = 'B') as b_acc_delay_s,
        max(cacc_delay_s) filter (where route = 'B') as b_cacc_delay_s,
        max(n_runs_acc) as n_runs_acc,
        max(n_runs_cacc) as n_runs_cacc,
        max(vehicles_per_run) filter (where route = 'A') as vehicles_per_run_a,
        max(vehicles_per_run) filter (where route = 'B') as vehicles_per_run_b
    from cells
    group by scenario, model, context_id, share_pct, class
)

select * from final
order by
    scenario,
    model,
    context_id,
    share_pct,
    case class when 'ordinary' then 0 when 'equipped' then 1 else 2 end
