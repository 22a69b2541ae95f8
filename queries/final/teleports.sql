-- teleports: one row per SUMO teleport: when, which vehicle, where it started and ended, and why
-- inputs: events (kind 'teleport': source = the lane it left, detail
--   'reason=jam;lane=m1_0;edge=m1' plus ';end_t=412.3;end_lane=m2_0;end_edge=m2' when it
--   reappeared)
-- grain: one row per teleport event (run_id, t_s, veh_id)
-- units: s
-- outputs: run_id, t_s (s, start of the teleport), veh_id, vtype, edge, lane, reason (SUMO's
--   words: jam, yield, wrong lane, collision, ...; 'unknown' when the run's log gave none), end_t_s
--   (s, null when it never reappeared), end_edge, end_lane, duration_s (s, end_t_s - t_s)
-- notes: SUMO teleports a vehicle that waited time_to_teleport_s (300 s) at the head of a lane
--   (grid-lock: 'jam' on a priority road with no room ahead, 'yield' on a minor road without
--   a gap, 'wrong lane' stuck on a lane without a connection to its next edge) or that
--   collided; the reason and lane come from SUMO's warning line, the end from libsumo's
--   ending-teleport list. Runs recorded before this detail existed ('start') give reason
--   'unknown' and null places.
with tp as (
    select
        run_id,
        t as t_s,
        veh_id,
        vtype,
        nullif(regexp_extract(detail, '(^|;)edge=([^;]*)', 2), '') as edge,
        coalesce(source, nullif(regexp_extract(detail, '(^|;)lane=([^;]*)', 2), '')) as lane,
        coalesce(nullif(regexp_extract(detail, '(^|;)reason=([^;]*)', 2), ''), 'unknown')
            as reason,
        try_cast(regexp_extract(detail, '(^|;)end_t=([^;]*)', 2) as double) as end_t_s,
        nullif(regexp_extract(detail, '(^|;)end_edge=([^;]*)', 2), '') as end_edge,
        nullif(regexp_extract(detail, '(^|;)end_lane=([^;]*)', 2), '') as end_lane
    from events
    where kind = 'teleport'
),

final as (
    select
        run_id,
        t_s,
        veh_id,
        vtype,
        edge,
        lane,
        reason,
        end_t_s,
        end_edge,
        end_lane,
        end_t_s - t_s as duration_s
    from tp
)

select * from final
order by run_id, t_s, veh_id
