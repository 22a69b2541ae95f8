-- macro_contours: flow, speed and density over time and space (the paper's contour figure), per
--   macro run
-- inputs: runs (simulator = 'macro'), links
-- tunables: macro_x_min_m, macro_x_max_m (space window, default the whole road), macro_t_max_s
--   (default the whole run), macro_min_density_vpkm (below it a link counts as empty: default
--   0.01 veh/km)
-- grain: one row per (run_id, t, link) recorded
-- units: s, m (from the first signal, downstream positive), veh/h, m/s, veh/km
-- outputs: run_id, experiment, model, a_max (m/s^2), t (s), link (1-based), x_m (m, link start),
--   x_mid_m (m, link centre), flow_vph (veh/h, flow out of the link), speed_mps (m/s, null
--   where the link is empty), link_speed_mps (m/s, the model's V_i even where empty),
--   density_vpkm (veh/km)
-- notes: the speed of an empty link is a model variable (the leader speed of the link behind it),
-- not the speed of any vehicle: speed_mps leaves it out so that a contour shows vehicles only.
with macro_runs as (
    select
        run_id,
        experiment,
        model,
        a_max,
        cast(json_extract(config_json, '$.dx_m') as double) as dx_m
    from runs
    where simulator = 'macro'
),

windowed as (
    select l.*
    from links as l
    where
        l.x >= coalesce(getvariable('macro_x_min_m'), -1e300)
        and l.x <= coalesce(getvariable('macro_x_max_m'), 1e300)
        and l.t <= coalesce(getvariable('macro_t_max_s'), 1e300)
),

final as (
    select
        w.run_id,
        r.experiment,
        r.model,
        r.a_max,
        w.t,
        w.link,
        w.x as x_m,
        w.x + r.dx_m / 2 as x_mid_m,
        w.f * 3600.0 as flow_vph,
        case
            when w.rho * 1000.0 >= coalesce(getvariable('macro_min_density_vpkm'), 0.01)
                then w.V
        end as speed_mps,
        w.V as link_speed_mps,
        w.rho * 1000.0 as density_vpkm
    from windowed as w
    inner join macro_runs as r on r.run_id = w.run_id
)

select * from final
order by run_id, t, link
