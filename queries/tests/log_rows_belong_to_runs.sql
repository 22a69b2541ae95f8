-- log_rows_belong_to_runs: every steps, events and links row belongs to a run of runs
-- inputs: runs, steps, events, links
-- grain: one row per (table, run_id) of rows without a run
-- units: rows
-- outputs: table_name, run_id, n_rows
with
orphans as (
    select 'steps' as table_name, run_id from steps
    where run_id not in (select r.run_id from runs as r)
    union all
    select 'events', run_id from events
    where run_id not in (select r.run_id from runs as r)
    union all
    select 'links', run_id from links
    where run_id not in (select r.run_id from runs as r)
),

final as (
    select table_name, run_id, count(*) as n_rows
    from orphans
    group by table_name, run_id
)

select * from final
order by table_name, run_id
