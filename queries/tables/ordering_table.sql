-- ordering_table: equipped vehicles at the head, the tail, interleaved or random (section 4)
-- inputs: penetration (queries/final/penetration.sql, over one ordering study)
-- grain: one row per experiment x model x kind x share > 0
-- units: vehicles in the counting window
-- outputs: experiment, model, kind, share (0-1), head (veh), tail (veh), interleave (veh),
--   random_median (veh), random_q1 (veh), random_q3 (veh), baseline (veh, share 0),
--   head25_beats_tail50 (the paper: 25 % at the head beats 50 % at the tail),
--   interleave_gain_over_acc (veh, interleaved CACC minus interleaved ACC: the paper finds none)
-- notes: each placement's value is the median over the case's orderings; variable models
--   (the models in the paper's order).
with
p as (select * from penetration where share > 0),

base as (
    select experiment, model, median as baseline
    from penetration
    where share = 0 and kind = 'acc'
),

wide as (
    select
        experiment,
        model,
        kind,
        share,
        max(median) filter (where placement = 'head') as head,
        max(median) filter (where placement = 'tail') as tail,
        max(median) filter (where placement = 'interleave') as interleave,
        max(median) filter (where placement = 'random') as random_median,
        max(q1) filter (where placement = 'random') as random_q1,
        max(q3) filter (where placement = 'random') as random_q3
    from p
    group by all
),

final as (
    select
        w.*,
        b.baseline,
        (
            select h.head from wide as h
            where h.experiment = w.experiment and h.model = w.model and h.kind = w.kind
                and h.share = 0.25
        ) > (
            select t.tail from wide as t
            where t.experiment = w.experiment and t.model = w.model and t.kind = w.kind
                and t.share = 0.5
        ) as head25_beats_tail50,
        w.interleave - (
            select a.interleave from wide as a
            where a.experiment = w.experiment and a.model = w.model and a.kind = 'acc'
                and a.share = w.share
        ) as interleave_gain_over_acc
    from wide as w
    inner join base as b using (experiment, model)
)

select * from final
order by experiment, list_position(cast(getvariable('models') as varchar[]), model), kind, share
