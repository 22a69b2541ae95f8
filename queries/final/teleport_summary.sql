-- teleport_summary: per SUMO run, teleports per 1000 departed vehicles by reason, collisions,
--   emergency braking and stops
-- inputs: runs (simulator = 'sumo'), teleports (the view of queries/final/teleports.sql),
--   vehicle_trips (departed vehicles, one row each: queries/intermediate/vehicle_trips.sql),
--   events (kinds collision, emergency_braking, emergency_stop, sumo_statistics)
-- grain: one row per SUMO run
-- units: vehicles; teleports per 1000 departed vehicles; counts
-- outputs: run_id, scenario, kind, share, seed, n_departed (veh), n_teleports,
--   teleports_per_1000_veh, jam_per_1000_veh, yield_per_1000_veh, wrong_lane_per_1000_veh,
--   other_per_1000_veh (collision, unknown, ...), collisions, emergency_braking, emergency_stops
-- notes: collisions count the collision events (libsumo's collision list, one per collider and
--   step). emergency_braking / emergency_stops count SUMO's warnings of the run (a vehicle
--   braking harder than its decel, stopping at a lane end); they are null for runs recorded
--   before SUMO's log was read (no 'sumo_statistics' event), never a false 0. The
--   sumo_statistics event holds SUMO's own totals (--statistic-output) for checking.
with sumo_runs as (
    select run_id, scenario, kind, share, seed
    from runs
    where simulator = 'sumo'
),

departed as (
    select run_id, count(*) as n_departed
    from vehicle_trips
    group by run_id
),

counts as (
    select
        run_id,
        count(*) filter (where kind = 'collision') as collisions,
        count(*) filter (where kind = 'emergency_braking') as emergency_braking,
        count(*) filter (where kind = 'emergency_stop') as emergency_stops,
        count(*) filter (where kind = 'sumo_statistics') > 0 as has_log
    from events
    where kind in ('collision', 'emergency_braking', 'emergency_stop', 'sumo_statistics')
    group by run_id
),

by_reason as (
    select
        run_id,
        count(*) as n_teleports,
        count(*) filter (where reason = 'jam') as n_jam,
        count(*) filter (where reason = 'yield') as n_yield,
        count(*) filter (where reason = 'wrong lane') as n_wrong_lane
    from teleports
    group by run_id
),

final as (
    select
        r.run_id,
        r.scenario,
        r.kind,
        r.share,
        r.seed,
        coalesce(d.n_departed, 0) as n_departed,
        coalesce(b.n_teleports, 0) as n_teleports,
        round(1000.0 * coalesce(b.n_teleports, 0) / nullif(d.n_departed, 0), 3)
            as teleports_per_1000_veh,
        round(1000.0 * coalesce(b.n_jam, 0) / nullif(d.n_departed, 0), 3) as jam_per_1000_veh,
        round(1000.0 * coalesce(b.n_yield, 0) / nullif(d.n_departed, 0), 3)
            as yield_per_1000_veh,
        round(1000.0 * coalesce(b.n_wrong_lane, 0) / nullif(d.n_departed, 0), 3)
            as wrong_lane_per_1000_veh,
        round(
            1000.0
            * coalesce(b.n_teleports - b.n_jam - b.n_yield - b.n_wrong_lane, 0)
            / nullif(d.n_departed, 0),
            3
        ) as other_per_1000_veh,
        coalesce(c.collisions, 0) as collisions,
        case when c.has_log then c.emergency_braking end as emergency_braking,
        case when c.has_log then c.emergency_stops end as emergency_stops
    from sumo_runs as r
    left join departed as d on d.run_id = r.run_id
    left join counts as c on c.run_id = r.run_id
    left join by_reason as b on b.run_id = r.run_id
)

select * from final
order by run_id
