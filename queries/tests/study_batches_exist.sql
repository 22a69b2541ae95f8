-- study_batches_exist: every batch a study records is a batch of the store
-- inputs: study_batches, batches
-- grain: one row per (study_id, batch_id) whose batch is missing
-- units: none
-- outputs: study_id, name, batch_id, role
with final as (
    select study_id, name, batch_id, role
    from study_batches
    where batch_id not in (select b.batch_id from batches as b)
)

select * from final
order by study_id, batch_id
