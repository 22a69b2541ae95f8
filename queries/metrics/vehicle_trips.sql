-- vehicle_trips: one row per vehicle that arrived, with its route, travel time and wait to enter
-- inputs: events (kind 'depart' with detail 'route=A;class=acc;scheduled_s=12.30', kind 'arrive')
-- grain: one row per (run_id, veh_id) of an arrived vehicle
-- units: s
-- outputs: run_id, veh_id (the int32 vehicle number), route (A, B, other, or '' without one),
--   vtype, depart_t (s,
--   insertion into the network), arrive_t (s, the vehicle's first arrive event), travel_s (s,
--   arrive_t - depart_t, as SUMO's tripinfo duration), delay_s (s, insertion minus the
--   scheduled depart: the wait to enter the network)
-- notes: the per-vehicle input of travel_times.sql and platoon_links.sql; vehicles that never
--   arrive are left out (count them from the events table).
with departs as (
    select
        run_id,
        veh_id,
        t as depart_t,
        vtype,
        regexp_extract(detail, 'route=([^;]*)', 1) as route,
        try_cast(regexp_extract(detail, 'scheduled_s=([^;]*)', 1) as double) as scheduled_s
    from events
    where kind = 'depart'
),

arrives as (
    select run_id, veh_id, min(t) as arrive_t
    from events
    where kind = 'arrive'
    group by run_id, veh_id
),

final as (
    select
        d.run_id,
        d.veh_id,
        d.route,
        d.vtype,
        d.depart_t,
        a.arrive_t,
        a.arrive_t - d.depart_t as travel_s,
        d.depart_t - d.scheduled_s as delay_s
    from departs as d
    inner join arrives as a on a.run_id = d.run_id and a.veh_id = d.veh_id
)

select * from final
order by run_id, veh_id
