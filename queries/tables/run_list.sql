-- run_list: the runs of a selection, one line each (acclab runs)
-- inputs: runs
-- grain: one row per run_id
-- units: a_max m/s^2; share 0-1
-- outputs: run_id, simulator, experiment, model, a_max (m/s^2), kind, share (0-1), placement,
--   pattern (whole: a table display elides, csv and json never do), seed, replicate,
--   batch_id, sweep_id,
--   created_at
with
final as (
    select
        run_id,
        simulator,
        experiment,
        model,
        a_max,
        kind,
        share,
        placement,
        pattern,
        seed,
        replicate,
        batch_id,
        sweep_id,
        created_at
    from runs
)

select * from final
order by created_at, run_id
