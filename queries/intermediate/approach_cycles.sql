-- approach_cycles: vehicles served by each green (green + yellow) of each signalized approach,
--   and whether that cycle's queue cleared
-- inputs: events (kind = 'signal': source = signal id, detail 'phase=0;state=GGyr;...;links=
--   e1,e1,e2,e3'; kind = 'edge_exit': source = edge id, one per vehicle per edge it left),
--   queue_lengths (the view of queries/final/queue_lengths.sql: per-cycle clears), signal_links
--   (the view of queries/intermediate/signal_links.sql: each link's state and approach edge)
-- grain: one row per run x signal x approach edge x green of that approach
-- units: vehicles; seconds
-- outputs: run_id, tls, approach, cycle, green_start_s (s), open_end_s (s, the end of green
--   + yellow), open_s (s), served_veh (veh), clears (bool, null without queue samples)
-- notes: an approach is open while any state letter of its links (the 'links=' list names the
--   approach edge of each letter) is G, g, y or Y, leaving out a link that is open in every signal
--   state of the run (a permanent green arrow) when another of its links closes, as
--   queue_lengths.sql does; it opens at a change to open and closes at the next change to closed
--   (the end of the run's signal log when it never closes: that last open interval is left out, it
--   is not a whole green). served_veh counts the vehicles whose exit from the approach edge (SUMO's
--   vehroute exit time: the vehicle's front leaves the edge at the stop line) falls in
--   green_start_s <= t < open_end_s. cycle numbers the greens of the approach in order, as
--   queue_lengths.sql does (both start at the same change to green), and clears is that cycle's
--   queue_lengths.clears.
with
approach_states as (
    select
        run_id,
        tls,
        approach,
        t,
        bool_or(substring(state, idx, 1) in ('G', 'g', 'y', 'Y')) as open,
        bool_or(substring(state, idx, 1) in ('G', 'g')) as green
    from signal_links
    group by all
),

changes as (
    select
        *,
        lag(open) over (partition by run_id, tls, approach order by t) as prev_open,
        lag(green) over (partition by run_id, tls, approach order by t) as prev_green
    from approach_states
),

greens as (
    select
        o.run_id,
        o.tls,
        o.approach,
        o.t as green_start_s,
        (
            select min(c.t) from changes as c
            where
                c.run_id = o.run_id and c.tls = o.tls and c.approach = o.approach
                and c.t > o.t and not c.open
        ) as open_end_s
    from changes as o
    where o.green and (o.prev_green is null or not o.prev_green)
),

numbered as (
    select
        *,
        row_number() over (partition by run_id, tls, approach order by green_start_s) as cycle
    from greens
),

exits as (
    select run_id, source as approach, t from events where kind = 'edge_exit'
),

served as (
    select n.run_id, n.tls, n.approach, n.cycle, count(x.t) as served_veh
    from numbered as n
    left join exits as x
        on
            x.run_id = n.run_id and x.approach = n.approach
            and x.t >= n.green_start_s and x.t < n.open_end_s
    where n.open_end_s is not null
    group by all
),

final as (
    select
        n.run_id,
        n.tls,
        n.approach,
        n.cycle,
        n.green_start_s,
        n.open_end_s,
        n.open_end_s - n.green_start_s as open_s,
        s.served_veh,
        q.clears
    from numbered as n
    inner join served as s
        on s.run_id = n.run_id and s.tls = n.tls and s.approach = n.approach
        and s.cycle = n.cycle
    left join queue_lengths as q
        on q.run_id = n.run_id and q.tls = n.tls and q.approach = n.approach
        and q.cycle_start_s = n.green_start_s
)

select * from final
order by run_id, tls, approach, cycle
