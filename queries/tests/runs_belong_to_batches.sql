-- runs_belong_to_batches: every run has a batch_id and case_id, and its batch is in batches
-- inputs: runs, batches
-- grain: one row per failing run
-- units: none
-- outputs: run_id, batch_id, case_id, problem
with final as (
    select run_id, batch_id, case_id, 'no batch_id or case_id' as problem
    from runs
    where batch_id is null or case_id is null
    union all
    select run_id, batch_id, case_id, 'batch not in batches' as problem
    from runs
    where batch_id is not null and batch_id not in (select b.batch_id from batches as b)
)

select * from final
order by run_id, problem
