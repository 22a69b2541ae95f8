-- penetration: vehicles through the first signal per case, over its orderings (paper sec. 4).
-- inputs: runs (micro), throughput (queries/final/throughput.sql, detector 'x0')
-- grain: one row per case (runs.case_id: one configuration, all its orderings and seeds) and kind;
--   two configurations never share a row, even when the descriptor columns are equal
-- units: vehicles in the counting window (veh; veh/min for the default 60 s window)
-- outputs: experiment, model, a_max (m/s^2), kind, share (0-1), placement, n_vehicles, case_id,
--   orderings (runs, the n of the statistics),
--   median, q1, q3 (quartiles, linear interpolation), min, max, mean (veh),
--   seeds (distinct seeds), window_s (s)
-- notes: a share-0 case has no kind of its own: it is listed under both acc and cacc so that
--   each penetration curve starts from the same baseline.
with first_signal as (
    select run_id, vehicles, window_s
    from throughput
    where detector = 'x0'
),

micro_runs as (
    select
        run_id, case_id, experiment, model, a_max, kind, share, placement, seed,
        cast(json_extract(config_json, '$.n_vehicles') as integer) as n_vehicles
    from runs
    where simulator = 'micro'
),

expanded as (
    select r.* replace (k.kind as kind)
    from micro_runs as r
    inner join (values ('acc'), ('cacc')) as k (kind)
        on r.kind = k.kind or r.share = 0
),

final as (
    select
        r.experiment,
        r.model,
        r.a_max,
        r.kind,
        r.share,
        r.placement,
        r.n_vehicles,
        r.case_id,
        count(*) as orderings,
        median(f.vehicles) as median,
        quantile_cont(f.vehicles, 0.25) as q1,
        quantile_cont(f.vehicles, 0.75) as q3,
        min(f.vehicles) as min,
        max(f.vehicles) as max,
        avg(f.vehicles) as mean,
        string_agg(distinct cast(r.seed as varchar), ',') as seeds,
        any_value(f.window_s) as window_s
    from expanded as r
    inner join first_signal as f using (run_id)
    group by all
)

select * from final
order by experiment, model, a_max, kind, placement, share, case_id
