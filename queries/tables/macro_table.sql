-- macro_table: micro vs macro vehicles through the first signal (red light, 60 s)
-- inputs: study_batches (roles of the macro study), throughput (micro, detector 'x0'),
--   macro_throughput (queries/final/macro_throughput.sql), runs
-- grain: one row per (model, a_max)
-- units: vehicles in the counting window
-- outputs: model, a_max (m/s^2), paper_micro (veh, the paper's Table 3), micro (veh),
--   macro_default (veh), macro_paper_literal (veh), default_minus_micro (veh)
-- notes: each cell is the one batch whose role in the study says what it is
--   ('default/...', 'paper_literal/...', 'micro/...'). Variables: study_id, paper_table3 (as
--   for table3.sql), models (the paper's order).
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

roles as (
    select batch_id, split_part(role, '/', 1) as variant
    from study_batches
    where study_id = cast(getvariable('study_id') as varchar)
),

micro as (
    select r.model, r.a_max, t.vehicles
    from throughput as t
    inner join runs as r using (run_id)
    inner join roles using (batch_id)
    where roles.variant = 'micro' and t.detector = 'x0'
),

macro as (
    select
        r.model,
        r.a_max,
        max(m.vehicles) filter (where roles.variant = 'default') as macro_default,
        max(m.vehicles) filter (where roles.variant = 'paper_literal') as macro_paper_literal
    from macro_throughput as m
    inner join runs as r using (run_id)
    inner join roles using (batch_id)
    group by all
),

final as (
    select
        m.model,
        m.a_max,
        p.paper as paper_micro,
        m.vehicles as micro,
        c.macro_default,
        c.macro_paper_literal,
        c.macro_default - m.vehicles as default_minus_micro
    from micro as m
    inner join macro as c using (model, a_max)
    inner join paper as p
        on p.model = m.model and p.a_max = m.a_max and p.experiment = 'red_light'
)

select * from final
order by a_max, list_position(cast(getvariable('models') as varchar[]), model)
