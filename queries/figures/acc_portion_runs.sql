-- acc_portion_runs: the runs of the ACC-portion figures: 0 %, and 50 % and 100 % random
--   placement (replicate 0) of ACC and CACC
-- inputs: runs (simulator = 'micro')
-- grain: one row per case label (kind and share)
-- units: share 0-1
-- outputs: case_label ('none 0.0', 'acc 0.5', ...), run_ids (sorted: a figure draws one)
-- notes: variables experiment, model, a_max (m/s^2).
with
final as (
    select
        coalesce(case when share = 0 then 'none' else kind end, 'none') || ' '
        || cast(coalesce(share, 0) as varchar) as case_label,
        list(run_id order by run_id) as run_ids
    from runs
    where
        simulator = 'micro'
        and experiment = cast(getvariable('experiment') as varchar)
        and model = cast(getvariable('model') as varchar)
        and abs(a_max - cast(getvariable('a_max') as double)) < 1e-9
        and (coalesce(share, 0) = 0 or abs(share - 0.5) < 1e-9 or abs(share - 1) < 1e-9)
        and (placement = 'random' or coalesce(share, 0) = 0)
        and replicate = 0
    group by all
)

select * from final
order by case_label
