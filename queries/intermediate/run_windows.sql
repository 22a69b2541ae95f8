-- run_windows: the counting window of every run, THE rule of every file that counts crossings
-- inputs: runs (count_window_start_s, count_window_s, duration_s)
-- grain: one row per run_id
-- units: s
-- outputs: run_id, case_id, window_start_s (s), window_s (s, the window's length),
--   window_end_s (s, window_start_s + window_s)
-- notes: a crossing at t counts when window_start_s <= t < window_end_s (strictly before the
--   end: the paper's "vehicles per minute" from green). The start is count_window_start_s,
--   else 0; the length is count_window_s, else duration_s (a SUMO run has no counting window
--   of its own: its demand period), else unbounded ('infinity', a run that records neither).
--   throughput.sql, headways.sql, macro_throughput.sql and discharge_headways.sql read the
--   window from here.
with
windows as (
    select
        run_id,
        case_id,
        cast(coalesce(count_window_start_s, 0.0) as double) as window_start_s,
        cast(coalesce(count_window_s, duration_s, 'infinity'::double) as double) as window_s
    from runs
),

final as (
    select
        run_id,
        case_id,
        window_start_s,
        window_s,
        window_start_s + window_s as window_end_s
    from windows
)

select * from final
order by run_id
