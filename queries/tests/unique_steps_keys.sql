-- unique_steps_keys: (run_id, veh_id, t) is the key of steps (one row per vehicle and step)
-- inputs: steps
-- grain: one row per key that appears more than once
-- units: t s
-- outputs: run_id, veh_id, t (s), n_rows
with final as (
    select run_id, veh_id, t, count(*) as n_rows
    from steps
    group by run_id, veh_id, t
    having count(*) > 1
)

select * from final
order by run_id, veh_id, t
