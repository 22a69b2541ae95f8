-- throughput: vehicles crossing each detector within the run's counting window.
-- inputs: runs (simulator: micro and macro runs always have a row for 'x0'), run_windows (the
--   counting window: queries/intermediate/run_windows.sql), events (kind = 'detector')
-- grain: one row per (run_id, detector)
-- units: vehicles (count), veh_per_min (veh/min), times in s from the start of green
-- outputs: run_id, detector, window_start_s (s), window_s (s), vehicles (veh),
--   veh_per_min (veh/min), last_in_window_s (s, last counted crossing),
--   first_after_window_s (s, first crossing not counted; null if none was simulated)
-- notes: a crossing counts when window_start_s <= t < window_start_s + window_s (strictly
--   before the end: the paper's "vehicles per minute" from green, pipeline/errata.md; the
--   window is run_windows.sql's). Micro and macro runs always have a row for the first
--   signal's detector 'x0', with 0 when nothing crossed.
with crossings as (
    select run_id, source as detector, t
    from events
    where kind = 'detector'
),

detectors as (
    select distinct run_id, detector from crossings
    union
    select run_id, 'x0' as detector from runs where simulator in ('micro', 'macro')
),

windows as (
    select run_id, window_start_s, window_s from run_windows
),

counted as (
    select
        d.run_id,
        d.detector,
        w.window_start_s,
        w.window_s,
        count(*) filter (
            where c.t >= w.window_start_s and c.t < w.window_start_s + w.window_s
        ) as vehicles,
        max(c.t) filter (
            where c.t >= w.window_start_s and c.t < w.window_start_s + w.window_s
        ) as last_in_window_s,
        min(c.t) filter (where c.t >= w.window_start_s + w.window_s) as first_after_window_s
    from detectors as d
    inner join windows as w using (run_id)
    left join crossings as c on c.run_id = d.run_id and c.detector = d.detector
    group by d.run_id, d.detector, w.window_start_s, w.window_s
),

final as (
    select
        run_id,
        detector,
        window_start_s,
        window_s,
        vehicles,
        vehicles * 60.0 / window_s as veh_per_min,
        last_in_window_s,
        first_after_window_s
    from counted
)

select * from final
order by run_id, detector
