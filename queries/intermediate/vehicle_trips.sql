-- vehicle_trips: one row per departed vehicle, with its route, class, travel time and wait to
--   enter
-- inputs: events (kind 'depart' with detail 'route=A;class=acc;scheduled_s=12.30;...', kind
--   'arrive'), runs (simulator, config_json step_length_s)
-- grain: one row per (run_id, veh_id) with a depart event
-- units: s; m (length_m)
-- outputs: run_id, veh_id (the int32 vehicle number), route (A, B, other, or 'none' without
--   one), vtype ('unknown' without one), class (ordinary, equipped or other: the equipped
--   class), vtype_id (the scenario's vType id), vclass (SUMO vClass), route_id (the
--   scenario's route id), from_edge (first edge of the route), to_edge (last edge),
--   length_m (m), sumo_id (SUMO's vehicle id), depart_t (s, insertion into the network),
--   arrive_t (s, null while it has not arrived), travel_s (s, arrive_t - depart_t, as SUMO's
--   tripinfo duration; null while not arrived), delay_s (s, insertion minus the scheduled
--   depart: the wait to enter the network; null without scheduled_s)
-- notes: THE parser of depart and arrive events: run_travel_times.sql (per run) and
--   route_trips.sql (arrived vehicles by route group and class) read it. The rules, where
--   older copies disagreed:
--   - route: the 'route=' field of the depart detail, matched at a field start ('(^|;)route=',
--     so 'subroute=' never matches); missing or empty is 'none' (not '');
--   - vtype: the depart event's vtype; missing is 'unknown' (not null, so that a pooled 'all'
--     row and a per-type row never both have a null key);
--   - class, THE vehicle class rule of every travel-time table: vtype 'ordinary' is
--     'ordinary', 'acc' and 'cacc' are 'equipped', anything else ('unknown') is 'other';
--   - the scenario's own description of the vehicle, from the depart detail of SUMO runs:
--     vtype_id ('vtype_id='), vclass ('vclass='), route_id ('route_id='), from_edge
--     ('from='), to_edge ('to='), length_m ('length_m='), sumo_id ('sumo_id='); values are
--     percent-decoded (a value holding ';', '=' or '%' is written %3B, %3D, %25); a key the
--     event lacks (a batch written before the key existed, micro and macro runs) or an empty
--     value is null, never an error;
--   - two depart events of one vehicle: the first (smallest t) is the insertion, and route,
--     vtype and every detail field come from that same event (not any depart's);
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

fields as (
    -- the depart detail's fields, each matched at a field start, percent-decoded
    select
        run_id,
        veh_id,
        depart_t,
        vtype,
        regexp_extract(detail, '(^|;)route=([^;]*)', 2) as route,
        regexp_extract(detail, '(^|;)scheduled_s=([^;]*)', 2) as scheduled_s,
        url_decode(nullif(regexp_extract(detail, '(^|;)vtype_id=([^;]*)', 2), '')) as vtype_id,
        url_decode(nullif(regexp_extract(detail, '(^|;)vclass=([^;]*)', 2), '')) as vclass,
        url_decode(nullif(regexp_extract(detail, '(^|;)route_id=([^;]*)', 2), '')) as route_id,
        url_decode(nullif(regexp_extract(detail, '(^|;)from=([^;]*)', 2), '')) as from_edge,
        url_decode(nullif(regexp_extract(detail, '(^|;)to=([^;]*)', 2), '')) as to_edge,
        try_cast(regexp_extract(detail, '(^|;)length_m=([^;]*)', 2) as double) as length_m,
        url_decode(nullif(regexp_extract(detail, '(^|;)sumo_id=([^;]*)', 2), '')) as sumo_id
    from departs
),

final as (
    select
        d.run_id,
        d.veh_id,
        coalesce(url_decode(nullif(d.route, '')), 'none') as route,
        coalesce(d.vtype, 'unknown') as vtype,
        case
            when d.vtype = 'ordinary' then 'ordinary'
            when d.vtype in ('acc', 'cacc') then 'equipped'
            else 'other'
        end as class,
        d.vtype_id,
        d.vclass,
        d.route_id,
        d.from_edge,
        d.to_edge,
        d.length_m,
        d.sumo_id,
        d.depart_t - coalesce(c.stamp_lag_s, 0.0) as depart_t,
        a.arrive_t - coalesce(c.stamp_lag_s, 0.0) as arrive_t,
        a.arrive_t - d.depart_t as travel_s,
        d.depart_t - coalesce(c.stamp_lag_s, 0.0) - try_cast(d.scheduled_s as double) as delay_s
    from fields as d
    left join arrives as a on d.run_id = a.run_id and d.veh_id = a.veh_id
    left join clock as c on d.run_id = c.run_id
)

select * from final
order by run_id, veh_id
