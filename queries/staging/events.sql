-- stg_events: one row per thing that happened, every simulator.
-- inputs: {source} (events.parquet of every complete batch)
-- grain: one event (run_id, t, kind, source, veh_id)
-- units: t s, v m/s, gap m
-- outputs: run_id, t, kind, source, veh_id, vtype, v, gap, detail
with source as (
    select * from {source}
),
renamed as (
    select
        cast(run_id as varchar) as run_id,
        cast(t as double) as t,
        cast(kind as varchar) as kind,
        cast(source as varchar) as source,
        try_cast(veh_id as integer) as veh_id,
        cast(vtype as varchar) as vtype,
        cast(v as double) as v,
        cast(gap as double) as gap,
        cast(detail as varchar) as detail
    from source
)
select * from renamed
