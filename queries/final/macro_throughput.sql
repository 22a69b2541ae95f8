-- macro_throughput: vehicles through the first signal in the counting window, per macro run, with
--   the run's variant
-- inputs: runs (simulator = 'macro'), run_windows (the counting window:
--   queries/intermediate/run_windows.sql), events (kind = 'detector', source =
--   getvariable('macro_detector') or 'x0')
-- grain: one row per macro run
-- units: vehicles; veh/h; s; m/s^2
-- outputs: run_id, experiment, model, a_max (m/s^2), flux, gap_mode, iidm_close_exponent,
--   convection, red_light_leader, detector_convention, window_start_s (s), window_s (s),
--   vehicles (veh, crossings with start <= t < start + window), flow_vph (veh/h, vehicles /
--   window),
--   first_t_s (s, first crossing in the window), last_t_s (s, last crossing in the window)
-- notes: the count itself is the same query as for micro runs: count(*) of detector events at x0
--   with
-- t in the window. A run with no crossing has vehicles = 0 (left join), never a missing row.
with macro_runs as (
    select
        run_id,
        experiment,
        model,
        a_max,
        w.window_start_s,
        w.window_s,
        json_extract_string(config_json, '$.flux') as flux,
        json_extract_string(config_json, '$.gap_mode') as gap_mode,
        json_extract_string(config_json, '$.iidm_close_exponent') as iidm_close_exponent,
        json_extract_string(config_json, '$.convection') as convection,
        json_extract_string(config_json, '$.red_light_leader') as red_light_leader,
        json_extract_string(config_json, '$.detector_convention') as detector_convention
    from runs
    inner join run_windows as w using (run_id)
    where simulator = 'macro'
),

crossings as (
    select run_id, t
    from events
    where kind = 'detector' and source = coalesce(getvariable('macro_detector'), 'x0')
),

counted as (
    select
        r.run_id,
        count(c.t) as vehicles,
        min(c.t) as first_t_s,
        max(c.t) as last_t_s
    from macro_runs as r
    left join crossings as c
        on
            c.run_id = r.run_id
            and c.t >= r.window_start_s
            and c.t < r.window_start_s + r.window_s
    group by r.run_id
),

final as (
    select
        r.run_id,
        r.experiment,
        r.model,
        r.a_max,
        r.flux,
        r.gap_mode,
        r.iidm_close_exponent,
        r.convection,
        r.red_light_leader,
        r.detector_convention,
        r.window_start_s,
        r.window_s,
        c.vehicles,
        c.vehicles * 3600.0 / r.window_s as flow_vph,
        c.first_t_s,
        c.last_t_s
    from macro_runs as r
    inner join counted as c on c.run_id = r.run_id
)

select * from final
order by experiment, model, a_max, flux, gap_mode, iidm_close_exponent, convection,
    red_light_leader, detector_convention, run_id
