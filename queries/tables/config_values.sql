-- config_values: the distinct values one config field takes in one simulator's runs
-- inputs: runs (simulator, config_json)
-- grain: one row per distinct value
-- units: the field's own
-- outputs: v (the JSON value)
-- notes: variables simulator, json_path ('$.ordinary.tau_s').
with
final as (
    select distinct json_extract(config_json, cast(getvariable('json_path') as varchar)) as v
    from runs
    where
        simulator = cast(getvariable('simulator') as varchar)
        and json_extract(config_json, cast(getvariable('json_path') as varchar)) is not null
)

select * from final
order by v
