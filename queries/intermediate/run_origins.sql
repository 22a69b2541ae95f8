-- run_origins: the clock origin of every run, THE rule of every file that turns t_s into a
--   timestamp of a controller log
-- inputs: runs (config_json: 'origin' for an imported log)
-- grain: one row per run_id
-- units: timestamp
-- outputs: run_id, origin (timestamp: an imported log's midnight, 1970-01-01 00:00:00 for a
--   simulated run)
-- notes: an imported controller log records its first day's midnight as 'origin' in its
--   config (pipeline/ingest/hires.py); a simulated run has none, so its clock starts at the
--   epoch. hires_events.sql, split_failures.sql and arrivals_on_green.sql read it from here.
with
origins as (
    select
        run_id,
        coalesce(
            try_cast(json_extract_string(config_json, '$.origin') as timestamp),
            timestamp '1970-01-01 00:00:00'
        ) as origin
    from runs
),

final as (
    select run_id, origin from origins
)

select * from final
order by run_id
