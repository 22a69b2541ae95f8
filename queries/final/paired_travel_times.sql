-- paired_travel_times: same-seed differences of mean travel time between the arms of the SUMO study
-- inputs: run_arms (arm, seed, share and context of each run: queries/intermediate/run_arms.sql),
--   route_run_means (per-run means by route group and class:
--   queries/intermediate/route_run_means.sql)
-- grain: one row per (comparison, context_id, share_pct, route, class, seed)
-- units: seconds; share in percent
-- outputs: comparison (acc_vs_0, cacc_vs_0, cacc_vs_acc, extra_vs_base, equipped_vs_ordinary,
--   cacc_step), context_id, share_pct (%, the share of arm b), share_a_pct (%, of arm a),
--   route (the route group of route_trips.sql: A, B, an O-D or 'all'), class (all, ordinary,
--   equipped, vclass:..., vtype:...; for equipped_vs_ordinary the arm, acc or cacc_base),
--   seed, a_s (s, arm a's run mean), b_s (s, arm b's run mean), diff_s (s, b_s - a_s)
-- notes: an arm is one configuration of the study (run_arms.sql): 0 % (no equipped vehicle),
--   ACC at a share (no platoons), CACC at a share with platoons on the base ("P", or an
--   explicit edge list) or the extra ("(P)") links. A difference pairs the two arms' runs of
--   the same seed (SUMO's demand and the equipped draw depend on the seed only, so the pair
--   differs in the arm alone) within one context (the configuration less seed, share, kind
--   and platoon links: runs of other durations or demand are never paired). Comparisons, b
--   minus a: acc_vs_0 (ACC s % minus 0 %), cacc_vs_0 (CACC base s % minus 0 %), cacc_vs_acc
--   (CACC base minus ACC, same share), extra_vs_base (CACC extra minus CACC base, same
--   share), equipped_vs_ordinary (equipped minus ordinary vehicles of one run, ACC and CACC
--   base: comparison names the kind in class), cacc_step (CACC base at a share minus the
--   next lower share, 0 % below 25 %).
with
arms as (
    select run_id, seed, context_id, share_pct, arm
    from run_arms
    where simulator = 'sumo'
),

means as (
    select
        a.run_id,
        a.seed,
        a.context_id,
        a.share_pct,
        a.arm,
        m.route,
        m.class,
        m.travel_s as mean_s
    from route_run_means as m
    inner join arms as a using (run_id)
),

pairs as (
    -- (comparison, arm a, arm b, share of a relative to b)
    select * from (values
        ('acc_vs_0', 'none', 'acc', 'zero'),
        ('cacc_vs_0', 'none', 'cacc_base', 'zero'),
        ('cacc_vs_acc', 'acc', 'cacc_base', 'same'),
        ('extra_vs_base', 'cacc_base', 'cacc_extra', 'same'),
        ('cacc_step', 'cacc_base', 'cacc_base', 'lower'),
        ('cacc_step', 'none', 'cacc_base', 'lower')
    ) as p (comparison, arm_a, arm_b, share_rule)
),

shares as (
    select distinct context_id, share_pct from arms
),

lower_share as (
    select s.context_id, s.share_pct, max(l.share_pct) as lower_pct
    from shares as s
    inner join shares as l on l.context_id = s.context_id and l.share_pct < s.share_pct
    group by s.context_id, s.share_pct
),

between_arms as (
    select
        p.comparison,
        b.context_id,
        b.share_pct,
        a.share_pct as share_a_pct,
        b.route,
        b.class,
        b.seed,
        a.mean_s as a_s,
        b.mean_s as b_s
    from pairs as p
    inner join means as b on b.arm = p.arm_b and b.share_pct > 0
    inner join means as a
        on
            a.arm = p.arm_a
            and a.context_id = b.context_id
            and a.seed = b.seed
            and a.route = b.route
            and a.class = b.class
    left join lower_share as ls on ls.context_id = b.context_id and ls.share_pct = b.share_pct
    where
        case p.share_rule
            when 'zero' then a.share_pct = 0
            when 'same' then a.share_pct = b.share_pct
            else a.share_pct = ls.lower_pct
        end
),

within_runs as (
    select
        'equipped_vs_ordinary' as comparison,
        e.context_id,
        e.share_pct,
        e.share_pct as share_a_pct,
        e.route,
        e.arm as class,
        e.seed,
        o.mean_s as a_s,
        e.mean_s as b_s
    from means as e
    inner join means as o
        on o.run_id = e.run_id and o.route = e.route and o.class = 'ordinary'
    where e.class = 'equipped' and e.arm in ('acc', 'cacc_base')
),

final as (
    select *, b_s - a_s as diff_s from between_arms
    union all
    select *, b_s - a_s as diff_s from within_runs
)

select * from final
order by comparison, context_id, route, class, share_pct, seed
