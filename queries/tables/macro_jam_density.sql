-- macro_jam_density: the jam densities 1 / (g_min + l) of the stored macro runs
-- inputs: runs (simulator = 'macro', config_json $.g_min_m, $.length_m)
-- grain: one row per distinct jam density
-- units: veh/m
-- outputs: rho_j (veh/m)
with
final as (
    select distinct
        1.0 / (cast(json_extract(config_json, '$.g_min_m') as double)
            + cast(json_extract(config_json, '$.length_m') as double)) as rho_j
    from runs
    where simulator = 'macro'
)

select * from final
order by rho_j
