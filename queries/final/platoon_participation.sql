-- platoon_participation: on the platoon links, the share of CACC vehicles that join a platoon,
--   platoon sizes and time as a follower, per case over its seeds (from events only)
-- inputs: events (kind 'platoon_join': source = platoon id, detail 'role=follower;edge=e1';
--   kind 'platoon_leave'; kind 'edge_exit'), vehicle_trips (the view of
--   queries/intermediate/vehicle_trips.sql: which vehicles are CACC), run_arms (the view of
--   queries/intermediate/run_arms.sql: arm, platoon_edges)
-- grain: one row per case_id with CACC vehicles (a case: one configuration over seeds)
-- units: vehicles; seconds; shares in [0, 1]
-- outputs: scenario, context_id, case_id, arm, platoon_links (the config's value: base,
--   extra or an edge list), share_pct (%), n_runs, n_link_edges,
--   link_edges (comma list), n_cacc_on_links (veh), n_joined (veh), join_share,
--   n_platoons, mean_platoon_size_veh (veh), max_platoon_size_veh (veh),
--   follower_time_s (s, total), follower_time_per_joined_s (s)
-- notes: the platoon links are the run's explicit edge list (run_arms.platoon_edges) when it
--   has one, else every normal edge (junction-internal ':J2_0' edges left out, and joins on
--   them too) on which any run of the case had a platoon_join (the keyword
--   link sets, base and extra, are resolved inside the simulator and not logged; an enabled
--   edge where no run ever formed a platoon is then missing). A CACC vehicle is on the links
--   when it left one of them (edge_exit) or joined on one; it joined when it has a
--   platoon_join (as follower, or as the leader a follower joined) on a link edge. A
--   platoon's size is the number of distinct vehicles that joined its id (members ever,
--   leader included; a split's new piece is a platoon of its own only through its own
--   joins). Time as a follower: from each follower join to the vehicle's next platoon_leave
--   (the end of the run's log when none follows). Runs without CACC vehicles give no row.
with
arms as (
    select run_id, scenario, context_id, case_id, arm, platoon_links, share_pct, platoon_edges
    from run_arms
),

joins as (
    select
        e.run_id,
        e.source as platoon_id,
        e.veh_id,
        e.t,
        regexp_extract(e.detail, '(^|;)role=([^;]*)', 2) as role,
        regexp_extract(e.detail, '(^|;)edge=([^;]*)', 2) as edge
    from events as e
    where e.kind = 'platoon_join'
),

explicit_links as (
    select case_id, unnest(cast(json(platoon_edges) as varchar[])) as edge
    from arms
    where platoon_edges is not null
),

joined_links as (
    select distinct a.case_id, j.edge
    from joins as j
    inner join arms as a on a.run_id = j.run_id
    where
        a.case_id not in (select case_id from explicit_links)
        and not starts_with(j.edge, ':')
),

links as (
    select distinct case_id, edge from explicit_links
    union
    select case_id, edge from joined_links
),

cacc as (
    select distinct run_id, veh_id from vehicle_trips where vtype = 'cacc'
),

on_links as (
    select distinct a.run_id, a.case_id, x.veh_id
    from events as x
    inner join arms as a on a.run_id = x.run_id
    inner join links as l on l.case_id = a.case_id and l.edge = x.source
    semi join cacc as c on c.run_id = x.run_id and c.veh_id = x.veh_id
    where x.kind = 'edge_exit'
    union
    select distinct a.run_id, a.case_id, j.veh_id
    from joins as j
    inner join arms as a on a.run_id = j.run_id
    inner join links as l on l.case_id = a.case_id and l.edge = j.edge
),

link_joins as (
    select j.*, a.case_id
    from joins as j
    inner join arms as a on a.run_id = j.run_id
    semi join links as l on l.case_id = a.case_id and l.edge = j.edge
),

sizes as (
    select case_id, run_id, platoon_id, count(distinct veh_id) as size_veh
    from link_joins
    group by all
),

leaves as (
    select run_id, veh_id, t from events where kind = 'platoon_leave'
),

log_end as (
    select run_id, max(t) as end_t from events group by run_id
),

follower_spells as (
    select
        j.case_id,
        j.run_id,
        j.veh_id,
        coalesce(
            (select min(l.t) from leaves as l
             where l.run_id = j.run_id and l.veh_id = j.veh_id and l.t >= j.t),
            e.end_t
        ) - j.t as spell_s
    from link_joins as j
    inner join log_end as e on e.run_id = j.run_id
    where j.role = 'follower'
),

per_case as (
    select
        a.scenario,
        a.context_id,
        a.case_id,
        a.arm,
        a.platoon_links,
        a.share_pct,
        count(distinct a.run_id) as n_runs
    from arms as a
    semi join cacc as c on c.run_id = a.run_id
    group by all
),

link_sets as (
    select case_id, count(*) as n_link_edges, string_agg(edge, ',' order by edge) as link_edges
    from links
    group by all
),

on_counts as (
    select case_id, count(*) as n_cacc_on_links from on_links group by all
),

joined_counts as (
    select case_id, count(distinct (run_id, veh_id)) as n_joined from link_joins group by all
),

size_stats as (
    select
        case_id,
        count(*) as n_platoons,
        round(avg(size_veh), 2) as mean_platoon_size_veh,
        max(size_veh) as max_platoon_size_veh
    from sizes
    group by all
),

follower_totals as (
    select case_id, sum(spell_s) as follower_time_s from follower_spells group by all
),

final as (
    select
        p.scenario,
        p.context_id,
        p.case_id,
        p.arm,
        p.platoon_links,
        p.share_pct,
        p.n_runs,
        coalesce(l.n_link_edges, 0) as n_link_edges,
        l.link_edges,
        coalesce(o.n_cacc_on_links, 0) as n_cacc_on_links,
        coalesce(j.n_joined, 0) as n_joined,
        round(coalesce(j.n_joined, 0) / nullif(o.n_cacc_on_links, 0), 3) as join_share,
        coalesce(z.n_platoons, 0) as n_platoons,
        z.mean_platoon_size_veh,
        z.max_platoon_size_veh,
        round(coalesce(f.follower_time_s, 0), 1) as follower_time_s,
        round(f.follower_time_s / nullif(j.n_joined, 0), 1) as follower_time_per_joined_s
    from per_case as p
    left join link_sets as l on l.case_id = p.case_id
    left join on_counts as o on o.case_id = p.case_id
    left join joined_counts as j on j.case_id = p.case_id
    left join size_stats as z on z.case_id = p.case_id
    left join follower_totals as f on f.case_id = p.case_id
)

select * from final
order by scenario, context_id, share_pct, arm, case_id
