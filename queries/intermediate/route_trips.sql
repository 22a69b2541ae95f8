-- route_trips: arrived vehicles by route group, once in each class they belong to
-- inputs: vehicle_trips (the view of queries/intermediate/vehicle_trips.sql), runs (scenario)
-- grain: one row per arrived vehicle and class: (run_id, veh_id, class), with class its
--   equipped class ('ordinary' or 'equipped'), 'all', and, where its depart event names them,
--   'vclass:<SUMO vClass>' and 'vtype:<the scenario's vType id>'
-- units: s
-- outputs: run_id, veh_id, route (the route group: a route label such as A or B, an O-D
--   'from_edge>to_edge', or 'all'), class, travel_s (s), delay_s (s)
-- notes: THE grouping of every travel-time table (route_run_means.sql and the tables built on
--   it: travel_times, platoon_links, route_travel_times, route_platoon_links,
--   travel_time_spread, paired_travel_times). The grouping is the tunable trip_grouping:
--   'route': the route labels of the depart events (route=A/B from 'routes' in the SUMO
--     config or the scenario's acclab.json, else the scenario's own route id); vehicles on no
--     labelled route ('other', 'none') are left out, as in the paper's Tables 6 and 7;
--   'od': every vehicle by its first and last edge (from_edge>to_edge; 'none' where the depart
--     event does not name them, as in batches written before those keys existed);
--   'none': every vehicle in one group 'all';
--   'auto' (the default): 'route' for the runs of a scenario whose vehicles have route labels
--     of the config (a label other than the vehicle's own route id: a scenario's named
--     routes without an acclab.json are no grouping), else 'none'.
--   The classes are those of vehicle_trips.sql (its class column is the one classing rule);
--   vehicles that have not arrived are left out.
-- tunables: trip_grouping ('auto')
with
params as (
    select cast(coalesce(getvariable('trip_grouping'), 'auto') as varchar) as grouping
),

trips as (
    select
        t.*,
        r.scenario,
        bool_or(t.route not in ('other', 'none') and t.route is distinct from t.route_id)
            over (partition by r.scenario) as labelled
    from vehicle_trips as t
    inner join runs as r on t.run_id = r.run_id
),

grouped as (
    select
        t.*,
        case
            when p.grouping = 'route' or (p.grouping = 'auto' and t.labelled)
                then case when t.route not in ('other', 'none') then t.route end
            when p.grouping = 'od'
                then coalesce(t.from_edge || '>' || t.to_edge, 'none')
            when p.grouping in ('none', 'auto')
                then 'all'
            else error('trip_grouping must be auto, route, od or none, not ' || p.grouping)
        end as route_group
    from trips as t
    cross join params as p
    where t.arrive_t is not null
),

classes as (
    select run_id, veh_id, route_group, class, travel_s, delay_s from grouped
    union all
    select run_id, veh_id, route_group, 'all' as class, travel_s, delay_s from grouped
    union all
    select run_id, veh_id, route_group, 'vclass:' || vclass as class, travel_s, delay_s
    from grouped
    where vclass is not null
    union all
    select run_id, veh_id, route_group, 'vtype:' || vtype_id as class, travel_s, delay_s
    from grouped
    where vtype_id is not null
),

final as (
    select run_id, veh_id, route_group as route, class, travel_s, delay_s
    from classes
    where route_group is not null
)

select * from final
order by run_id, veh_id, class
