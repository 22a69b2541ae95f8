-- accepted_values: event kinds, vehicle types and platoon roles take their documented values
-- inputs: events, steps
-- grain: one row per (table, column, value) outside the accepted set
-- units: rows
-- outputs: table_name, column_name, value, n_rows
-- notes: the accepted sets are those of eventlog/schema.py's documentation: event kinds of every
--   simulator, vtypes ordinary / acc / cacc, platoon roles standalone / leader / follower.
with
bad as (
    select 'events' as table_name, 'kind' as column_name, kind as value
    from events
    where kind is null or kind not in (
        'detector', 'signal', 'platoon_join', 'platoon_leave', 'platoon_split',
        'platoon_leader_change', 'depart', 'arrive', 'teleport', 'collision', 'queue',
        'emergency_braking', 'emergency_stop', 'sumo_statistics',
        'detector_config', 'detector_on', 'detector_off', 'phase_config', 'phase', 'phase_end',
        'edge_exit', 'controller'
    )
    union all
    select 'events', 'vtype', vtype
    from events
    where vtype is not null and vtype not in ('ordinary', 'acc', 'cacc')
    union all
    select 'steps', 'vtype', vtype
    from steps
    where vtype is null or vtype not in ('ordinary', 'acc', 'cacc')
    union all
    select 'steps', 'platoon_role', platoon_role
    from steps
    where platoon_role is not null and platoon_role not in ('standalone', 'leader', 'follower')
),

final as (
    select table_name, column_name, value, count(*) as n_rows
    from bad
    group by table_name, column_name, value
)

select * from final
order by table_name, column_name, value
