-- queue_lengths: halting vehicles per signalized approach per signal cycle, and whether each
--   cycle's green serves the queue (the bottleneck test of the paper's section 6)
-- inputs: events (kind = 'queue': source = approach lane, detail 'edge=m1;halting=3', written
--   every queue_every_s; kind = 'signal': source = signal id, detail
--   'phase=0;state=GGrr;in=...;links=m1,m1,c2,c3'), steps (edge, v, t; for runs without queue
--   events), signal_links (the view of queries/intermediate/signal_links.sql: each link's
--   state and approach edge)
-- grain: one row per run x signal x approach edge x cycle of that approach (green start to the
--   next green start)
-- units: vehicles; seconds
-- outputs: run_id, tls, approach, cycle, cycle_start_s (s), green_end_s (s), cycle_end_s (s),
--   max_halting_veh (veh), mean_halting_veh (veh), min_halting_veh (veh), residual_veh (veh),
--   clears (bool), uncleared_streak (cycles), n_samples
-- Halting vehicles of an approach edge at a sample = the sum over its lanes of the 'queue' events
-- (SUMO's lane.getLastStepHaltingNumber: speed below 0.1 m/s), every queue_every_s (1 s); a queue
-- longer than the edge shows as the edge's storage, as in the paper's figure. Runs without queue
-- events (recorded before they existed, or queue_every_s = 0) fall back to the steps log: vehicles
-- of the edge with speed below getvariable('halting_speed_m_s') (default 0.1 m/s, SUMO's
-- threshold) at every recorded step. Either way every sample counts, an empty edge as 0.
-- An approach is green while any state character of its links (the 'links' list gives the approach
-- edge of each character) is G or g; a link that is G, g, y or Y in every signal state of the run
-- (a permanent green arrow) does not count, so that its approach still cycles with its other links
-- (an approach whose links all are keeps them all). residual_veh = halting vehicles at the last
-- sample at or before the end of the green: vehicles still standing when their green ends were not
-- served. A cycle clears when residual_veh <= getvariable('residual_queue_veh') (default 0). (The
-- minimum over the cycle is no test: a discharging queue moves as a whole, so it reaches 0 halting
-- even when the green cannot serve it.) uncleared_streak counts the cycles in a row, up to this
-- one, that did not clear: an approach whose streak keeps growing is a bottleneck.
-- Runs with neither queue events nor a steps log give no rows (never zeros).
with
approach_states as (
    select run_id, tls, approach, t, bool_or(substring(state, idx, 1) in ('G', 'g')) as green
    from signal_links
    group by all
),

changes as (
    select
        *,
        lag(green) over (partition by run_id, tls, approach order by t) as prev_green
    from approach_states
),

switches as (
    select run_id, tls, approach, t, green
    from changes
    where prev_green is null or green <> prev_green
),

cycles as (
    select
        run_id,
        tls,
        approach,
        t as cycle_start_s,
        lead(t) over w as green_end_s,
        lead(t, 2) over w as next_start_s,
        green
    from switches
    window w as (partition by run_id, tls, approach order by t)
    qualify green
),

numbered as (
    select
        *,
        row_number() over (partition by run_id, tls, approach order by cycle_start_s) as cycle
    from cycles
),

approaches as (
    select distinct run_id, tls, approach from numbered
),

queue_samples as (
    select
        run_id,
        regexp_extract(detail, 'edge=([^;]*)', 1) as approach,
        t,
        sum(cast(regexp_extract(detail, 'halting=([0-9]+)', 1) as integer)) as halting_veh
    from events
    where kind = 'queue'
    group by all
),

queue_runs as (
    select distinct run_id from queue_samples
),

steps_only as (
    select s.run_id, s.t, cast(s.edge as varchar) as edge, s.v
    from steps as s
    anti join queue_runs as q on q.run_id = s.run_id
),

sample_times as (
    select distinct run_id, t from queue_samples
    union
    select distinct run_id, t from steps_only
),

last_sample as (
    select run_id, max(t) as last_t from sample_times group by run_id
),

halting as (
    select run_id, approach, t, halting_veh from queue_samples
    union all
    select run_id, edge as approach, t, count(*) as halting_veh
    from steps_only
    where v < coalesce(getvariable('halting_speed_m_s'), 0.1)
    group by all
),

samples as (
    select a.run_id, a.tls, a.approach, s.t, coalesce(h.halting_veh, 0) as halting_veh
    from approaches as a
    inner join sample_times as s on s.run_id = a.run_id
    left join halting as h on h.run_id = a.run_id and h.approach = a.approach and h.t = s.t
),

in_cycle as (
    select
        s.*,
        c.cycle,
        c.cycle_start_s,
        coalesce(c.next_start_s, l.last_t) as cycle_end_s,
        coalesce(c.green_end_s, l.last_t) as green_end_s
    from samples as s
    asof inner join numbered as c
        on c.run_id = s.run_id and c.tls = s.tls and c.approach = s.approach
        and s.t >= c.cycle_start_s
    inner join last_sample as l on l.run_id = s.run_id
),

per_cycle as (
    select
        run_id,
        tls,
        approach,
        cycle,
        cycle_start_s,
        green_end_s,
        cycle_end_s,
        max(halting_veh) as max_halting_veh,
        round(avg(halting_veh), 2) as mean_halting_veh,
        min(halting_veh) as min_halting_veh,
        arg_max(halting_veh, t) filter (where t <= green_end_s) as residual_veh,
        count(*) as n_samples
    from in_cycle
    group by all
),

grouped as (
    select
        *,
        coalesce(residual_veh, 0) <= coalesce(getvariable('residual_queue_veh'), 0) as clears
    from per_cycle
),

streaks as (
    select
        *,
        sum(case when clears then 1 else 0 end) over (
            partition by run_id, tls, approach order by cycle
            rows between unbounded preceding and current row
        ) as clear_group
    from grouped
),

final as (
    select
        run_id,
        tls,
        approach,
        cycle,
        cycle_start_s,
        green_end_s,
        cycle_end_s,
        max_halting_veh,
        mean_halting_veh,
        min_halting_veh,
        residual_veh,
        clears,
        case
            when clears then 0
            else
                row_number() over (
                    partition by run_id, tls, approach, clear_group order by cycle
                ) - case when clear_group > 0 then 1 else 0 end
        end as uncleared_streak,
        n_samples
    from streaks
)

select * from final
order by run_id, tls, approach, cycle
