-- baseline_runs: the micro runs without equipped vehicles of one experiment and a_max, per model
-- inputs: runs (simulator = 'micro')
-- grain: one row per model
-- units: a_max m/s^2
-- outputs: model, run_ids (the runs of the panel, sorted: a figure draws exactly one)
-- notes: variables experiment, a_max (m/s^2).
with
final as (
    select model, list(run_id order by run_id) as run_ids
    from runs
    where
        simulator = 'micro'
        and experiment = cast(getvariable('experiment') as varchar)
        and abs(a_max - cast(getvariable('a_max') as double)) < 1e-9
        and coalesce(share, 0) = 0
    group by model
)

select * from final
order by model
