-- macro_contour_runs: the macro runs of the contour figure (the macro study's default variant)
-- inputs: runs (simulator = 'macro'), study_batches (role 'default/...')
-- grain: one row per a_max
-- units: a_max m/s^2
-- outputs: a_max (m/s^2), run_ids (sorted: a figure draws one per a_max)
-- notes: variable model.
with
final as (
    select r.a_max, list(distinct r.run_id order by r.run_id) as run_ids
    from runs as r
    inner join study_batches as sb on sb.batch_id = r.batch_id
    where
        sb.name = 'macro'
        and split_part(sb.role, '/', 1) = 'default'
        and r.simulator = 'macro'
        and r.experiment = 'red_light'
        and r.model = cast(getvariable('model') as varchar)
    group by r.a_max
)

select * from final
order by a_max
