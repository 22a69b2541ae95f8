-- stg_steps: one row per vehicle per recorded step, every simulator.
-- inputs: {source} (steps.parquet of every complete batch)
-- grain: (run_id, veh_id, t)
-- units: t s, x m, odometer_m m, v m/s, a m/s^2, gap m
-- outputs: run_id, t, veh_id (integer in every simulator; a batch of older code with SUMO's
--   string ids reads as null there), vtype, edge, lane,
--   x (corridor position: micro, macro), odometer_m (distance driven: SUMO), v, a, gap,
--   leader_id, cf_mode, platoon_id, platoon_role
with source as (
    -- union by name with no rows: a batch written before odometer_m existed reads it as null
    select * from {source}
    union all by name
    select cast(null as double) as odometer_m where false
),
renamed as (
    select
        cast(run_id as varchar) as run_id,
        cast(t as double) as t,
        try_cast(veh_id as integer) as veh_id,
        cast(vtype as varchar) as vtype,
        cast(edge as varchar) as edge,
        cast(lane as varchar) as lane,
        cast(x as double) as x,
        cast(odometer_m as double) as odometer_m,
        cast(v as double) as v,
        cast(a as double) as a,
        cast(gap as double) as gap,
        try_cast(leader_id as integer) as leader_id,
        cast(cf_mode as varchar) as cf_mode,
        cast(platoon_id as integer) as platoon_id,
        cast(platoon_role as varchar) as platoon_role
    from source
)
select * from renamed
