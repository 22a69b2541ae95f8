-- equilibrium_curve: the equilibrium flow against share, with the number of parameter sets
-- inputs: equilibrium (queries/final/equilibrium.sql)
-- grain: one row per (experiment, kind, share) of equilibrium.sql
-- units: s; veh/min; veh/h; veh
-- outputs: experiment, kind, share (0-1), headway_s (s), free_flow_veh_per_min (veh/min, the
--   free-road equilibrium), storage_veh (veh/min, the link capacity bound), veh_per_min
--   (veh/min, min(free flow, storage)), veh_per_h (veh/h), parameter_sets (a figure draws
--   one)
with
sets as (
    select
        *,
        count(distinct (tau_s, g_min_m, tau_equipped_s, g_min_equipped_m, v_max_mps, length_m,
            link_m)) over (partition by experiment, kind) as parameter_sets
    from equilibrium
),

final as (
    select
        experiment,
        kind,
        share,
        theta_s as headway_s,
        flow_free_vpm as free_flow_veh_per_min,
        capacity_vpm as storage_veh,
        flow_vpm as veh_per_min,
        60.0 * flow_vpm as veh_per_h,
        parameter_sets
    from sets
)

select * from final
order by experiment, kind, share
