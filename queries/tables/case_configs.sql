-- case_configs: one configuration per case of the selection
-- inputs: runs (case_id, config_json)
-- grain: one row per case_id
-- units: none
-- outputs: case_id, config (the case's config_json)
with
final as (
    select case_id, any_value(config_json) as config
    from runs
    group by case_id
)

select * from final
order by case_id
