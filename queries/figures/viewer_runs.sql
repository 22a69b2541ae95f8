-- viewer_runs: the runs rows of the runs a recording shows
-- inputs: runs
-- grain: one row per run_id in the variable run_ids
-- units: as runs
-- outputs: run_id, batch_id, case_id, sweep_id, simulator, scenario, experiment, model, a_max,
--   kind, share, placement, pattern, seed, replicate, dt_s, duration_s, count_window_start_s,
--   count_window_s, created_at, config_json, code_version, warnings
-- notes: variable run_ids (list).
with
final as (
    select
        run_id, batch_id, case_id, sweep_id, simulator, scenario, experiment, model, a_max,
        kind, share, placement, pattern, seed, replicate, dt_s, duration_s,
        count_window_start_s, count_window_s, created_at, config_json, code_version, warnings
    from runs
    where list_contains(cast(getvariable('run_ids') as varchar[]), run_id)
)

select * from final
order by run_id
