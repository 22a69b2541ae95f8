-- stg_links: one row per macro link per recorded step.
-- inputs: {source} (links.parquet of every complete macro batch)
-- grain: (run_id, link, t)
-- units: t s, x m (link start), rho veh/m, V m/s, f veh/s
-- outputs: run_id, t, link, x, rho, V, f
with source as (
    select * from {source}
),
renamed as (
    select
        cast(run_id as varchar) as run_id,
        cast(t as double) as t,
        cast(link as integer) as link,
        cast(x as double) as x,
        cast(rho as double) as rho,
        cast("V" as double) as "V",
        cast(f as double) as f
    from source
)
select * from renamed
