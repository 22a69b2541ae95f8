-- vehicle_segments: the time each vehicle spent on each edge of its route, its free-flow time
--   and delay, and the signal that edge leads to
-- inputs: events (kind 'edge_exit': source = edge id, t = SUMO's exit time; kind 'signal':
--   'links=' names each signal letter's approach edge), vehicle_trips (the view of
--   queries/intermediate/vehicle_trips.sql: route, vtype, depart_t)
-- grain: one row per run x vehicle x edge it left
-- units: seconds
-- outputs: run_id, veh_id, route, vtype, edge, edge_index (1-based order along the trip),
--   entry_s (s), exit_s (s), segment_s (s), free_flow_s (s), delay_s (s), approach_of (the
--   signal whose approach this edge is, else null), next_signal (the first signal whose
--   approach the vehicle leaves at or after this edge; 'none' after its last signal)
-- notes: segment_s = this edge's exit minus the previous edge's exit (the junction crossing
--   before the edge counts to it), or minus the vehicle's insertion (vehicle_trips.depart_t)
--   for its first edge. The run records neither edge lengths nor speed limits, so the
--   free-flow time is the fastest observed traversal: the minimum segment_s of the edge in
--   the run, taken separately over first edges (vehicles inserted on it) and over later ones.
--   It is a lower bound (a vehicle with a speed factor above 1 sets it), so delay_s =
--   segment_s - free_flow_s >= 0 counts all time above the run's fastest vehicle; an edge
--   traversed by one vehicle only has delay 0. Two exits of one edge by one vehicle (a loop)
--   are two rows.
with
approaches as (
    select distinct run_id, source as tls, unnest(
        string_split(regexp_extract(detail, '(^|;)links=([^;]*)', 2), ',')
    ) as edge
    from events
    where kind = 'signal' and detail like '%links=%'
),

approach_of as (
    -- an edge feeding two signals (none in a sane network) is given the first by id
    select run_id, edge, min(tls) as tls from approaches where edge <> '' group by all
),

exits as (
    select
        x.run_id,
        x.veh_id,
        x.source as edge,
        x.t as exit_s,
        row_number() over (partition by x.run_id, x.veh_id order by x.t, x.source)
            as edge_index
    from events as x
    where x.kind = 'edge_exit'
),

timed as (
    select
        x.*,
        v.route,
        v.vtype,
        coalesce(
            lag(x.exit_s) over (partition by x.run_id, x.veh_id order by x.edge_index),
            v.depart_t
        ) as entry_s,
        a.tls as approach_of
    from exits as x
    inner join vehicle_trips as v on v.run_id = x.run_id and v.veh_id = x.veh_id
    left join approach_of as a on a.run_id = x.run_id and a.edge = x.edge
),

segments as (
    select
        *,
        exit_s - entry_s as segment_s,
        coalesce(
            first_value(approach_of ignore nulls) over (
                partition by run_id, veh_id order by edge_index
                rows between current row and unbounded following
            ),
            'none'
        ) as next_signal
    from timed
),

free_flow as (
    select run_id, edge, edge_index = 1 as first_edge, min(segment_s) as free_flow_s
    from segments
    group by all
),

final as (
    select
        s.run_id,
        s.veh_id,
        s.route,
        s.vtype,
        s.edge,
        s.edge_index,
        s.entry_s,
        s.exit_s,
        s.segment_s,
        f.free_flow_s,
        s.segment_s - f.free_flow_s as delay_s,
        s.approach_of,
        s.next_signal
    from segments as s
    inner join free_flow as f
        on f.run_id = s.run_id and f.edge = s.edge and f.first_edge = (s.edge_index = 1)
)

select * from final
order by run_id, veh_id, edge_index
