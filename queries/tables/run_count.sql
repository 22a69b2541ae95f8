-- run_count: how many runs the catalog's selection holds
-- inputs: runs
-- grain: one row
-- units: runs
-- outputs: n (runs)
with
final as (
    select count(*) as n from runs
)

select * from final
