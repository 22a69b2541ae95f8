-- equilibrium: the paper's equilibrium flow f(lambda) beside every penetration case.
-- inputs: runs (micro; the vehicle-class parameters are read from config_json)
-- grain: one row per (experiment, kind, share lambda, parameter set) on a 1 % grid of lambda
-- units: theta_s (s), flow_free_vpm, capacity_vpm, flow_vpm (veh/min)
-- outputs: experiment, kind, share (lambda, 0-1), tau_s, g_min_m, tau_equipped_s,
--   g_min_equipped_m, v_max_mps, length_m, link_m (Delta), lanes (k), theta_s (eq.
--   modified_headway), flow_free_vpm = 60 / theta (eq. modified_max_flow), capacity_vpm =
--   k Delta / (lambda g' + (1 - lambda) g_min + l) (red light only, eq. modified_max_flow2),
--   flow_vpm = the smaller of the two
-- notes: the formula gives every CACC vehicle CACC parameters although a CACC vehicle behind
--   an ordinary one behaves as ACC: an upper bound, not a prediction (docs/micro.md). lanes k
--   defaults to 1 (variable equilibrium_lanes).
with params as (
    select distinct
        experiment,
        cast(json_extract(config_json, '$.ordinary.tau_s') as double) as tau_s,
        cast(json_extract(config_json, '$.ordinary.g_min_m') as double) as g_min_m,
        cast(json_extract(config_json, '$.acc.tau_s') as double) as acc_tau_s,
        cast(json_extract(config_json, '$.acc.g_min_m') as double) as acc_g_min_m,
        cast(json_extract(config_json, '$.cacc.tau_s') as double) as cacc_tau_s,
        cast(json_extract(config_json, '$.cacc.g_min_m') as double) as cacc_g_min_m,
        cast(json_extract(config_json, '$.v_max_mps') as double) as v_max_mps,
        cast(json_extract(config_json, '$.length_m') as double) as length_m,
        cast(json_extract(config_json, '$.signal_distance_m') as double) as link_m
    from runs
    where simulator = 'micro'
),

grid as (
    select p.*, k.kind, g.i / 100.0 as share
    from params as p
    cross join (values ('acc'), ('cacc')) as k (kind)
    cross join range(0, 101) as g (i)
),

curve as (
    select
        experiment,
        kind,
        share,
        tau_s,
        g_min_m,
        case when kind = 'acc' then acc_tau_s else cacc_tau_s end as tau_equipped_s,
        case when kind = 'acc' then acc_g_min_m else cacc_g_min_m end as g_min_equipped_m,
        v_max_mps,
        length_m,
        link_m,
        coalesce(getvariable('equilibrium_lanes'), 1) as lanes
    from grid
),

final as (
    select
        *,
        share * tau_equipped_s + (1 - share) * tau_s
            + (share * g_min_equipped_m + (1 - share) * g_min_m + length_m) / v_max_mps
            as theta_s,
        60.0 / theta_s as flow_free_vpm,
        case when experiment = 'red_light' then
            lanes * link_m / (share * g_min_equipped_m + (1 - share) * g_min_m + length_m)
        end as capacity_vpm,
        least(flow_free_vpm, coalesce(capacity_vpm, flow_free_vpm)) as flow_vpm
    from curve
)

select * from final
order by experiment, kind, tau_s, g_min_m, link_m, share
