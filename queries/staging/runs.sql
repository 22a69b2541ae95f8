-- stg_runs: one row per stored run, every simulator.
-- inputs: {source} (runs.parquet of every complete batch)
-- grain: run_id
-- units: a_max m/s^2, share 0-1, dt_s / duration_s / count_window_* s
-- outputs: run_id, batch_id, case_id (batch identity without the seed), sweep_id, simulator,
--   scenario, experiment, model, a_max (m/s^2), kind, share (0-1), placement, pattern, seed,
--   replicate, dt_s (s), duration_s (s),
--   count_window_start_s (s), count_window_s (s), created_at, config_json, code_version,
--   warnings
with source as (
    select * from {source}
),
renamed as (
    select
        cast(run_id as varchar) as run_id,
        cast(batch_id as varchar) as batch_id,
        cast(case_id as varchar) as case_id,
        cast(sweep_id as varchar) as sweep_id,
        cast(simulator as varchar) as simulator,
        cast(scenario as varchar) as scenario,
        cast(experiment as varchar) as experiment,
        cast(model as varchar) as model,
        cast(a_max as double) as a_max,
        cast(kind as varchar) as kind,
        cast(share as double) as share,
        cast(placement as varchar) as placement,
        cast(pattern as varchar) as pattern,
        cast(seed as bigint) as seed,
        cast(replicate as integer) as replicate,
        cast(dt_s as double) as dt_s,
        cast(duration_s as double) as duration_s,
        cast(count_window_start_s as double) as count_window_start_s,
        cast(count_window_s as double) as count_window_s,
        cast(created_at as varchar) as created_at,
        cast(config_json as varchar) as config_json,
        cast(code_version as varchar) as code_version,
        cast(warnings as varchar) as warnings
    from source
)
select * from renamed
