-- unique_run_ids: runs.run_id is unique (a dbt unique test; failing rows are returned)
-- inputs: runs
-- grain: one row per run_id that appears more than once
-- units: rows
-- outputs: run_id, n_rows
with final as (
    select run_id, count(*) as n_rows
    from runs
    group by run_id
    having count(*) > 1
)

select * from final
order by run_id
