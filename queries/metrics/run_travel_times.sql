-- run_travel_times: mean travel time and insertion delay per run, route and vehicle type
-- inputs: events (kind 'depart' with detail 'route=A;class=acc;scheduled_s=12.3', kind
--   'arrive'), runs
-- grain: one row per (run_id, route, vtype); 'all' in route and/or vtype pools that column
-- units: seconds, vehicles
-- outputs: run_id, simulator, scenario, model, kind, share, replicate, route, vtype,
--   n_departed, n_arrived, mean_travel_time_s (s, arrive t - depart t over arrived
--   vehicles), mean_insertion_delay_s (s, depart t - scheduled_s)
-- notes: the per-run input of compare (travel_times.sql is the paper's Table 6 layout, one
--   row per share and class over runs). A vehicle's first arrive event counts; vehicles that
--   have not arrived count in n_departed only. Route 'none' when the depart detail has none.
with
departs as (
    select
        run_id,
        cast(veh_id as varchar) as veh_id,
        min(t) as depart_t,
        any_value(coalesce(vtype, 'unknown')) as vtype,
        any_value(coalesce(nullif(regexp_extract(detail, '(^|;)route=([^;]*)', 2), ''), 'none'))
            as route,
        any_value(try_cast(regexp_extract(detail, '(^|;)scheduled_s=([^;]*)', 2) as double))
            as scheduled_s
    from events
    where kind = 'depart'
    group by run_id, cast(veh_id as varchar)
),

arrives as (
    select run_id, cast(veh_id as varchar) as veh_id, min(t) as arrive_t
    from events
    where kind = 'arrive'
    group by run_id, cast(veh_id as varchar)
),

trips as (
    select
        d.run_id,
        d.route,
        d.vtype,
        a.arrive_t - d.depart_t as travel_time_s,
        d.depart_t - d.scheduled_s as insertion_delay_s
    from departs as d
    left join arrives as a on d.run_id = a.run_id and d.veh_id = a.veh_id
),

grouped as (
    select
        run_id,
        case when grouping(route) = 1 then 'all' else route end as route,
        case when grouping(vtype) = 1 then 'all' else vtype end as vtype,
        count(*) as n_departed,
        count(travel_time_s) as n_arrived,
        avg(travel_time_s) as mean_travel_time_s,
        avg(insertion_delay_s) as mean_insertion_delay_s
    from trips
    group by grouping sets ((run_id, route, vtype), (run_id, route), (run_id, vtype), (run_id))
),

final as (
    select
        g.run_id,
        r.simulator,
        r.scenario,
        r.model,
        r.kind,
        r.share,
        r.replicate,
        g.route,
        g.vtype,
        g.n_departed,
        g.n_arrived,
        g.mean_travel_time_s,
        g.mean_insertion_delay_s
    from grouped as g
    inner join runs as r on g.run_id = r.run_id
)

select * from final
order by run_id, route, vtype
