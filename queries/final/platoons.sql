-- platoons: number, sizes and lifetimes of CACC platoons per edge
-- inputs: steps (platoon_id, platoon_role, edge, t; needs record_every_s > 0), events (kind =
--   'platoon_join', detail 'edge=...'), run_arms (kind, share, platoon links:
--   queries/intermediate/run_arms.sql)
-- grain: one row per run x edge on which a platoon member was recorded
-- units: vehicles; seconds
-- outputs: run_id, kind, share_pct (%), links (base, extra or none: run_arms.sql),
--   platoon_edges (an explicit edge list standing for base, else null), edge, n_platoons,
--   n_followers (veh), mean_size_veh (veh), max_size_veh (veh), mean_lifetime_s (s),
--   max_lifetime_s (s), follower_share (fraction)
-- A platoon is a platoon id of size >= 2 (the manager gives standalone CACC vehicles no id).
-- Rows on junction-internal edges (':J2_0') are left out: sizes and lifetimes count members on
-- normal edges only. Edges are those where the run's platoons formed (the edges named by its
-- platoon_join events): the manager acts once per period, so a member can be logged for one
-- period on the edge after the last enabled one, and that edge is not a platooning edge.
-- Its size at a recorded step is the number of steps rows with its id at that t (over all edges);
-- mean_size_veh averages that size over the platoon's rows on this edge. Lifetime = last minus
--   first
-- recorded t of the id (anywhere), so it is resolved to record_every_s. n_platoons counts ids
-- seen on the edge; n_followers distinct vehicles recorded there as followers; follower_share
-- is the fraction of CACC vehicle-steps on the edge that were followers.
with join_edges as (
    select distinct run_id, regexp_extract(detail, 'edge=([^;]*)', 1) as edge
    from events
    where kind = 'platoon_join'
),

all_members as (
    select run_id, t, veh_id, cast(edge as varchar) as edge, platoon_id,
        cast(platoon_role as varchar) as role
    from steps
    where platoon_id is not null and not starts_with(cast(edge as varchar), ':')
),

members as (
    select m.*
    from all_members as m
    semi join join_edges as j on j.run_id = m.run_id and j.edge = m.edge
),

sizes as (
    select run_id, platoon_id, t, count(*) as size_veh
    from all_members
    group by all
),

lifetimes as (
    select run_id, platoon_id, max(t) - min(t) as lifetime_s, max(size_veh) as max_size_veh
    from sizes
    group by all
),

on_edge as (
    select
        m.run_id,
        m.edge,
        count(distinct m.platoon_id) as n_platoons,
        count(distinct m.veh_id) filter (where m.role = 'follower') as n_followers,
        round(avg(s.size_veh), 2) as mean_size_veh,
        max(s.size_veh) as max_size_veh
    from members as m
    inner join sizes as s on s.run_id = m.run_id and s.platoon_id = m.platoon_id and s.t = m.t
    group by all
),

edge_lifetimes as (
    select e.run_id, e.edge, round(avg(l.lifetime_s), 1) as mean_lifetime_s,
        max(l.lifetime_s) as max_lifetime_s
    from (select distinct run_id, edge, platoon_id from members) as e
    inner join lifetimes as l on l.run_id = e.run_id and l.platoon_id = e.platoon_id
    group by all
),

cacc_steps as (
    select
        run_id,
        cast(edge as varchar) as edge,
        avg(case when platoon_role = 'follower' then 1.0 else 0.0 end) as follower_share
    from steps
    where vtype = 'cacc' and not starts_with(cast(edge as varchar), ':')
    group by all
),

final as (
    select
        o.run_id,
        r.kind,
        r.share_pct,
        r.links,
        r.platoon_edges,
        o.edge,
        o.n_platoons,
        o.n_followers,
        o.mean_size_veh,
        o.max_size_veh,
        l.mean_lifetime_s,
        l.max_lifetime_s,
        round(c.follower_share, 3) as follower_share
    from on_edge as o
    inner join edge_lifetimes as l on l.run_id = o.run_id and l.edge = o.edge
    left join cacc_steps as c on c.run_id = o.run_id and c.edge = o.edge
    left join run_arms as r on r.run_id = o.run_id
)

select * from final
order by run_id, edge
