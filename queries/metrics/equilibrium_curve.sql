-- equilibrium_curve: the paper's equilibrium flow as a function of the ACC/CACC share (eqs. 8-10).
-- inputs: none (constants; tunables as DuckDB variables, defaults from the paper's Tables 1 and 5)
-- grain: one row per (experiment, kind, share), share = 0, 0.01, ..., 1
-- units: share (0-1), headway_s (s), veh_per_min (veh/min), veh_per_h (veh/h)
-- outputs: experiment (free_road / red_light), kind (acc / cacc), share, headway_s
--   (theta(lambda) = lambda tau' + (1 - lambda) tau + (lambda g' + (1 - lambda) g_min + l) / v_max),
--   free_flow_veh_per_min (60 / theta), storage_veh (k Delta / (lambda g' + (1 - lambda) g_min + l);
--   null for free_road), veh_per_min (free_road: 60 / theta; red_light: the smaller of the two),
--   veh_per_h (60 x veh_per_min)
-- notes: the paper gives every equipped vehicle its own tau' and g', although a CACC vehicle
--   behind an ordinary one drives as ACC (NOTES.md): the curve is an upper bound. Variables:
--   eq_tau_s, eq_g_min_m, eq_length_m, eq_v_max_mps, eq_acc_tau_s, eq_acc_g_min_m,
--   eq_cacc_tau_s, eq_cacc_g_min_m, eq_link_m (Delta = 300), eq_lanes (k = 1).
with params as (
    select
        coalesce(getvariable('eq_tau_s'), 2.05) as tau_s,
        coalesce(getvariable('eq_g_min_m'), 4.0) as g_min_m,
        coalesce(getvariable('eq_length_m'), 5.0) as length_m,
        coalesce(getvariable('eq_v_max_mps'), 20.0) as v_max_mps,
        coalesce(getvariable('eq_link_m'), 300.0) as link_m,
        coalesce(getvariable('eq_lanes'), 1) as lanes
),

kinds as (
    select
        'acc' as kind,
        coalesce(getvariable('eq_acc_tau_s'), 1.1) as tau_eq_s,
        coalesce(getvariable('eq_acc_g_min_m'), 3.0) as g_eq_m
    union all
    select
        'cacc',
        coalesce(getvariable('eq_cacc_tau_s'), 0.8),
        coalesce(getvariable('eq_cacc_g_min_m'), 3.0)
),

grid as (
    select k.*, i / 100.0 as share, e.experiment
    from kinds as k
    cross join range(0, 101) as r (i)
    cross join (values ('free_road'), ('red_light')) as e (experiment)
),

curve as (
    select
        g.experiment,
        g.kind,
        g.share,
        g.share * g.tau_eq_s + (1 - g.share) * p.tau_s
        + (g.share * g.g_eq_m + (1 - g.share) * p.g_min_m + p.length_m) / p.v_max_mps
            as headway_s,
        case
            when g.experiment = 'red_light'
                then p.lanes * p.link_m
                / (g.share * g.g_eq_m + (1 - g.share) * p.g_min_m + p.length_m)
        end as storage_veh
    from grid as g
    cross join params as p
),

final as (
    select
        experiment,
        kind,
        share,
        headway_s,
        60.0 / headway_s as free_flow_veh_per_min,
        storage_veh,
        least(60.0 / headway_s, coalesce(storage_veh, 'infinity'::double)) as veh_per_min,
        60.0 * least(60.0 / headway_s, coalesce(storage_veh, 'infinity'::double)) as veh_per_h
    from curve
)

select * from final
order by experiment, kind, share
