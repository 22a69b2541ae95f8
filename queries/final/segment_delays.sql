-- segment_delays: where the time of routes A and B goes: mean time and delay per vehicle on
--   each signal-to-signal segment, per class and case over its seeds
-- inputs: vehicle_segments (the view of queries/intermediate/vehicle_segments.sql), run_arms
--   (the view of queries/intermediate/run_arms.sql), vehicle_trips (arrived vehicles of
--   routes A and B)
-- grain: one row per case_id x route x vtype (ordinary, acc, cacc and 'all') x segment
-- units: seconds per vehicle; shares in [0, 1]
-- outputs: scenario, context_id, case_id, arm, platoon_links (the config's value: base,
--   extra, none or an edge list), share_pct (%), route, vtype, segment (the
--   signal the segment ends at, 'none' for the rest of the trip after the last signal),
--   mean_edge_index (the mean position along the trip of the segment's edges, for ordering),
--   edges (comma list of the segment's edges), approach (the edge that enters the signal, the
--   one most of the segment's vehicles leave when a route group reaches it by several; ties:
--   the first in text order; null for 'none'), n_runs, n_veh, time_per_veh_s (s), delay_per_veh_s
--   (s), delay_share (of the route's and class's total delay)
-- notes: a segment is every edge from the one after the previous signal's approach up to and
--   including the approach of the signal it ends at (vehicle_segments.next_signal), so its
--   time is the drive to that signal plus the wait at it. Only vehicles that left every edge
--   of their route count, that is vehicles of route A or B that arrived (vehicle_trips
--   arrive_t): a vehicle still in the network has no time for its later segments. Means are
--   over all the case's vehicles of the route and class (seeds pooled): time_per_veh_s =
--   sum of segment times / vehicles, so the segments' time_per_veh_s add up to the mean
--   travel time less the time after the last exit. Rows of the same route and class share
--   the denominator n_veh.
with
trips as (
    select run_id, veh_id from vehicle_trips where route in ('A', 'B') and arrive_t is not null
),

segs as (
    select a.scenario, a.context_id, a.case_id, a.arm, a.platoon_links, a.share_pct, s.*
    from vehicle_segments as s
    inner join run_arms as a on a.run_id = s.run_id
    semi join trips as t on t.run_id = s.run_id and t.veh_id = s.veh_id
),

classed as (
    select * from segs
    union all
    select * replace ('all' as vtype) from segs
),

approach_counts as (
    select case_id, route, vtype, next_signal, edge, count(*) as n
    from classed
    where approach_of = next_signal
    group by all
),

main_approaches as (
    select case_id, route, vtype, next_signal, first(edge order by n desc, edge) as approach
    from approach_counts
    group by all
),

per_segment as (
    select
        c.scenario, c.context_id, c.case_id, c.arm, c.platoon_links, c.share_pct, c.route,
        c.vtype,
        c.next_signal as segment,
        round(avg(c.edge_index), 1) as mean_edge_index,
        string_agg(distinct c.edge, ',' order by c.edge) as edges,
        any_value(m.approach) as approach,
        sum(c.segment_s) as time_s,
        sum(c.delay_s) as delay_s
    from classed as c
    left join main_approaches as m
        on m.case_id = c.case_id and m.route = c.route and m.vtype = c.vtype
        and m.next_signal = c.next_signal
    group by c.scenario, c.context_id, c.case_id, c.arm, c.platoon_links, c.share_pct, c.route,
        c.vtype, c.next_signal
),

vehicles as (
    select
        case_id, route, vtype,
        count(distinct run_id) as n_runs,
        count(distinct (run_id, veh_id)) as n_veh,
        sum(delay_s) as total_delay_s
    from classed
    group by all
),

final as (
    select
        p.scenario,
        p.context_id,
        p.case_id,
        p.arm,
        p.platoon_links,
        p.share_pct,
        p.route,
        p.vtype,
        p.segment,
        p.mean_edge_index,
        p.edges,
        p.approach,
        v.n_runs,
        v.n_veh,
        round(p.time_s / v.n_veh, 1) as time_per_veh_s,
        round(p.delay_s / v.n_veh, 1) as delay_per_veh_s,
        round(p.delay_s / nullif(v.total_delay_s, 0), 3) as delay_share
    from per_segment as p
    inner join vehicles as v
        on v.case_id = p.case_id and v.route = p.route and v.vtype = p.vtype
)

select * from final
order by scenario, context_id, share_pct, arm, case_id, route, vtype, mean_edge_index, segment
