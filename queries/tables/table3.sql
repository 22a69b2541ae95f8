-- table3: the paper's Table 3 (vehicles through the first signal) beside ours
-- inputs: throughput (detector 'x0'), runs (a_max, experiment, model)
-- grain: one row per (a_max, experiment, model) run of the table3 study
-- units: vehicles in the counting window; s
-- outputs: a_max (m/s^2), experiment, model, ours (veh), paper (veh), match (ours = paper),
--   last_in_window_s (s), first_after_window_s (s), run_id
-- notes: variables: paper_table3 (the paper's cells: a list of {a_max, experiment, model,
--   paper}, pipeline.analysis.paper.TABLE3) and models (the models in the paper's order).
with
paper as (
    select p.*
    from (
        select unnest(
            cast(getvariable('paper_table3')
                as struct(a_max double, experiment varchar, model varchar, paper integer)[]),
            recursive := true
        )
    ) as p
),

final as (
    select
        r.a_max,
        r.experiment,
        r.model,
        t.vehicles as ours,
        p.paper,
        t.vehicles = p.paper as match,
        t.last_in_window_s,
        t.first_after_window_s,
        r.run_id
    from throughput as t
    inner join runs as r using (run_id)
    inner join paper as p using (a_max, experiment, model)
    where t.detector = 'x0'
)

select * from final
order by a_max, experiment, list_position(cast(getvariable('models') as varchar[]), model)
