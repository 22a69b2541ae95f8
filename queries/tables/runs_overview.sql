-- runs_overview: the runs of the catalog per simulator, experiment and model (the report)
-- inputs: runs
-- grain: one row per (simulator, experiment, model)
-- units: runs; batches
-- outputs: simulator, experiment, model, runs, batches, code_versions, first_created,
--   last_created
with
final as (
    select
        simulator,
        coalesce(experiment, '') as experiment,
        coalesce(model, '') as model,
        count(*) as runs,
        count(distinct batch_id) as batches,
        string_agg(distinct code_version, ', ') as code_versions,
        min(created_at) as first_created,
        max(created_at) as last_created
    from runs
    group by all
)

select * from final
order by simulator, experiment, model
