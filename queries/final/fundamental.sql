-- fundamental: flow-density-speed points of micro, macro and equilibrium on one table
-- inputs: steps (micro, SUMO), links (macro), runs (descriptors, duration_s)
-- grain: measured sources: one row per (run_id, edge, space window, time window) cell that
--   holds any vehicle time; source 'equilibrium': one row per (model, vtype, density point)
-- units: veh/h (flow), veh/km (density), m/s (speed), m, s
-- outputs: source (the run's simulator, e.g. micro / sumo / macro, or 'equilibrium'), run_id,
--   model, experiment, vtype ('all' for measured cells), edge, x_start_m (m), x_end_m (m),
--   t_start_s (s), t_end_s (s), n_vehicles, total_distance_m (m), total_time_s (s),
--   flow_veh_per_h (veh/h), density_veh_per_km (veh/km), speed_m_per_s (m/s)
-- notes: see docs/analytics.md.
--   Edie's generalized definitions over a cell of length L and duration T:
--   q = total distance travelled / (L T), k = total time spent / (L T), v = q / k.
--   A steps row stands for its vehicle's interval up to the vehicle's next row (distance =
--   change of x, time = change of t) and is credited whole to the cell holding its start; a
--   vehicle's last row closes its trajectory. A links row stands for rho * dx and f * dx over
--   the interval to the link's next row, dx = distance to the next link's start (the last
--   link takes its upstream neighbour's length): pick fd_window_m as a multiple of dx.
--   Cells are anchored at x = 0 (the micro signal) and t = 0; a cell's end is cut at the
--   run's duration_s. SUMO has no x: its odometer_m (distance driven) stands in, so SUMO
--   cells are split by edge.
--   Equilibrium: in Gipps, IIDM and Helly a = 0 at v = v_l with gap g_min + v tau (v <= v_max)
--   (the CACC blend adds nothing at equilibrium: a_CAH = 0 = a_IIDM), so every model has
--   the same curve q(k) = min(v_max k, (1 - k (g_min + l)) / tau), for k from 0 to the jam
--   density 1 / (g_min + l), plus the capacity point k_c = 1 / (g_min + l + v_max tau).
--   Parameters: the paper's Tables 1 and 5 (ordinary tau 2.05 s, g_min 4 m; acc 1.1 s, 3 m;
--   cacc 0.8 s, 3 m; l = 5 m, v_max = 20 m/s).
-- tunables: fd_window_s (10), fd_window_m (50), eq_points (100), eq_v_max_m_per_s (20),
--   eq_length_m (5)
with
params as (
    select
        cast(coalesce(getvariable('fd_window_s'), 10) as double) as window_s,
        cast(coalesce(getvariable('fd_window_m'), 50) as double) as window_m,
        cast(coalesce(getvariable('eq_points'), 100) as bigint) as eq_points,
        cast(coalesce(getvariable('eq_v_max_m_per_s'), 20) as double) as v_max_m_per_s,
        cast(coalesce(getvariable('eq_length_m'), 5) as double) as length_m
),

step_intervals as (
    select
        run_id,
        cast(veh_id as varchar) as veh_id,
        coalesce(cast(edge as varchar), 'main') as edge,
        t,
        coalesce(x, odometer_m) as x,
        lead(t) over w - t as dt_s,
        lead(coalesce(x, odometer_m)) over w - coalesce(x, odometer_m) as dx_m
    from steps
    window w as (partition by run_id, veh_id order by t)
),

step_cells as (
    select
        s.run_id,
        s.edge,
        floor(s.x / p.window_m) * p.window_m as x_start_m,
        floor(s.t / p.window_s) * p.window_s as t_start_s,
        count(distinct s.veh_id) as n_vehicles,
        sum(s.dx_m) as total_distance_m,
        sum(s.dt_s) as total_time_s
    from step_intervals as s
    cross join params as p
    where s.dt_s is not null and s.x is not null
    group by all
),

link_lengths as (
    select
        run_id,
        t,
        link,
        x,
        rho,
        f,
        coalesce(
            lead(x) over (partition by run_id, t order by link) - x,
            x - lag(x) over (partition by run_id, t order by link)
        ) as dx_m
    from links
),

link_intervals as (
    select
        *,
        lead(t) over (partition by run_id, link order by t) - t as dt_s
    from link_lengths
),

link_cells as (
    select
        l.run_id,
        'main' as edge,
        floor(l.x / p.window_m) * p.window_m as x_start_m,
        floor(l.t / p.window_s) * p.window_s as t_start_s,
        cast(null as bigint) as n_vehicles,
        sum(l.f * l.dx_m * l.dt_s) as total_distance_m,
        sum(l.rho * l.dx_m * l.dt_s) as total_time_s
    from link_intervals as l
    cross join params as p
    where l.dt_s is not null and l.dx_m is not null
    group by all
),

measured as (
    select
        r.simulator as source,
        c.run_id,
        r.model,
        r.experiment,
        'all' as vtype,
        c.edge,
        c.x_start_m,
        c.x_start_m + p.window_m as x_end_m,
        c.t_start_s,
        least(c.t_start_s + p.window_s, coalesce(r.duration_s, 'infinity'::double)) as t_end_s,
        c.n_vehicles,
        c.total_distance_m,
        c.total_time_s
    from (
        select * from step_cells
        union all
        select * from link_cells
    ) as c
    inner join runs as r on c.run_id = r.run_id
    cross join params as p
),

measured_points as (
    select
        *,
        total_distance_m / ((x_end_m - x_start_m) * (t_end_s - t_start_s)) * 3600.0
            as flow_veh_per_h,
        total_time_s / ((x_end_m - x_start_m) * (t_end_s - t_start_s)) * 1000.0
            as density_veh_per_km,
        case when total_time_s > 0 then total_distance_m / total_time_s end as speed_m_per_s
    from measured
    where t_end_s > t_start_s
),

vehicle_parameters as (
    select * from (
        values ('ordinary', 2.05, 4.0), ('acc', 1.1, 3.0), ('cacc', 0.8, 3.0)
    ) as v (vtype, tau_s, g_min_m)
),

models as (
    select * from (values ('gipps'), ('iidm'), ('helly')) as m (model)
),

equilibrium_densities as (
    select
        v.vtype,
        v.tau_s,
        v.g_min_m,
        i.range / p.eq_points / (v.g_min_m + p.length_m) as k_veh_per_m
    from vehicle_parameters as v
    cross join params as p
    cross join range(0, p.eq_points + 1) as i
    union all
    select
        v.vtype,
        v.tau_s,
        v.g_min_m,
        1.0 / (v.g_min_m + p.length_m + p.v_max_m_per_s * v.tau_s) as k_veh_per_m
    from vehicle_parameters as v
    cross join params as p
),

equilibrium_points as (
    select
        'equilibrium' as source,
        cast(null as varchar) as run_id,
        m.model,
        cast(null as varchar) as experiment,
        e.vtype,
        cast(null as varchar) as edge,
        cast(null as double) as x_start_m,
        cast(null as double) as x_end_m,
        cast(null as double) as t_start_s,
        cast(null as double) as t_end_s,
        cast(null as bigint) as n_vehicles,
        cast(null as double) as total_distance_m,
        cast(null as double) as total_time_s,
        greatest(
            0.0,
            least(
                p.v_max_m_per_s * e.k_veh_per_m,
                (1.0 - e.k_veh_per_m * (e.g_min_m + p.length_m)) / e.tau_s
            )
        ) * 3600.0 as flow_veh_per_h,
        e.k_veh_per_m * 1000.0 as density_veh_per_km
    from equilibrium_densities as e
    cross join models as m
    cross join params as p
),

final as (
    select * from measured_points
    union all
    select
        *,
        case
            when density_veh_per_km > 0 then flow_veh_per_h / density_veh_per_km / 3.6
            else (select v_max_m_per_s from params)
        end as speed_m_per_s
    from equilibrium_points
)

select * from final
order by source, run_id, model, vtype, edge, x_start_m, t_start_s, density_veh_per_km
