-- vehicle_trips: one row per departed vehicle, with its route, travel time and wait to enter
-- inputs: events (kind 'depart' with detail 'route=A;class=acc;scheduled_s=12.30', kind 'arrive'),
--   runs (simulator, config_json step_length_s)
-- grain: one row per (run_id, veh_id) with a depart event
-- units: s
-- outputs: run_id, veh_id (the int32 vehicle number), route (A, B, other, or 'none' without
--   one), vtype ('unknown' without one), depart_t (s, insertion into the network), arrive_t
--   (s, null while it has not arrived), travel_s (s, arrive_t - depart_t, as SUMO's tripinfo
--   duration; null while not arrived), delay_s (s, insertion minus the scheduled depart: the
--   wait to enter the network; null without scheduled_s)
-- notes: THE parser of depart and arrive events: run_travel_times.sql (per run) and
--   route_trips.sql (arrived vehicles of routes A/B, for travel_times and platoon_links) read
--   it. The rules, where two older copies disagreed:
--   - route: the 'route=' field of the depart detail, matched at a field start ('(^|;)route=',
--     so 'subroute=' never matches); missing or empty is 'none' (not '');
--   - vtype: the depart event's vtype; missing is 'unknown' (not null, so that a pooled 'all'
--     row and a per-type row never both have a null key);
--   - two depart events of one vehicle: the first (smallest t) is the insertion, and route,
--     vtype and scheduled_s come from that same event (not any depart's);
--   - two arrive events: the first (smallest t) is the arrival;
--   - an arrive without a depart is no trip (left out); vehicles are told apart by (run_id,
--     veh_id);
--   - SUMO's clock: the SUMO simulator stamps depart and arrive events with libsumo's time
--     after simulationStep(), one step after the time SUMO itself gives the insertion and the
--     arrival (tripinfo depart/arrival: the step in which they happened). depart_t and
--     arrive_t are SUMO's times (event t minus one step_length_s), so delay_s equals SUMO's
--     departDelay (0 for a vehicle inserted on time) and travel_s its duration.
with
clock as (
    -- how far a run's depart/arrive events are stamped after the step they happened in
    select
        run_id,
        case
            when simulator = 'sumo'
                then coalesce(cast(json_extract(config_json, '$.step_length_s') as double), 0.0)
            else 0.0
        end as stamp_lag_s
    from runs
),

departs as (
    select
        run_id,
        veh_id,
        min(t) as depart_t,
        arg_min(vtype, t) as vtype,
        arg_min(detail, t) as detail
    from events
    where kind = 'depart'
    group by run_id, veh_id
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
        coalesce(nullif(regexp_extract(d.detail, '(^|;)route=([^;]*)', 2), ''), 'none') as route,
        coalesce(d.vtype, 'unknown') as vtype,
        d.depart_t - coalesce(c.stamp_lag_s, 0.0) as depart_t,
        a.arrive_t - coalesce(c.stamp_lag_s, 0.0) as arrive_t,
        a.arrive_t - d.depart_t as travel_s,
        d.depart_t - coalesce(c.stamp_lag_s, 0.0)
        - try_cast(regexp_extract(d.detail, '(^|;)scheduled_s=([^;]*)', 2) as double) as delay_s
    from departs as d
    left join arrives as a on d.run_id = a.run_id and d.veh_id = a.veh_id
    left join clock as c on d.run_id = c.run_id
)

select * from final
order by run_id, veh_id
