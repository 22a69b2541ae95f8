-- queue_lengths: halting vehicles per signalized approach per signal cycle, and whether each cycle clears the queue (the bottleneck test of the paper's section 6)
-- inputs: steps (edge, v; needs record_every_s > 0), events (kind = 'signal': source = signal id, detail 'phase=0;state=...;in=edge1,edge2')
-- grain: one row per run x signal x approach edge x signal cycle (a cycle starts when the signal enters phase 0)
-- units: vehicles; seconds
-- outputs: run_id, tls, approach, cycle, cycle_start_s (s), cycle_end_s (s), max_halting_veh (veh), mean_halting_veh (veh), min_halting_veh (veh), clears (bool), uncleared_streak (cycles), n_samples
-- Halting = speed below getvariable('halting_speed_m_s') (default 0.1 m/s, SUMO's own halting
-- threshold), counted over all lanes of the approach edge at every recorded step (so a queue longer
-- than the edge shows as the edge's storage, as in the paper's figure). Derived from the steps log
-- rather than from detector events: every recorded step is a sample, and an empty edge counts 0.
-- A cycle clears when some sample in it has 0 halting vehicles; uncleared_streak counts the cycles
-- in a row, up to this one, that did not clear: an approach whose streak keeps growing is a
-- bottleneck. Runs without a steps log give no rows (never zeros).
with signal_events as (
    select
        run_id,
        source as tls,
        t,
        try_cast(regexp_extract(detail, 'phase=([0-9]+)', 1) as integer) as phase,
        regexp_extract(detail, 'in=([^;]*)', 1) as in_edges
    from events
    where kind = 'signal'
),

approaches as (
    select distinct run_id, tls, unnest(string_split(in_edges, ',')) as approach
    from signal_events
    where in_edges <> ''
),

cycle_starts as (
    select
        run_id,
        tls,
        t as cycle_start_s,
        lead(t) over (partition by run_id, tls order by t) as next_start_s,
        row_number() over (partition by run_id, tls order by t) as cycle
    from signal_events
    where phase = 0
),

sample_times as (
    select distinct run_id, t from steps
),

last_sample as (
    select run_id, max(t) as last_t from sample_times group by run_id
),

halting as (
    select run_id, cast(edge as varchar) as approach, t, count(*) as halting_veh
    from steps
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
    select s.*, c.cycle, c.cycle_start_s, coalesce(c.next_start_s, l.last_t) as cycle_end_s
    from samples as s
    asof inner join cycle_starts as c
        on c.run_id = s.run_id and c.tls = s.tls and s.t >= c.cycle_start_s
    inner join last_sample as l on l.run_id = s.run_id
),

per_cycle as (
    select
        run_id,
        tls,
        approach,
        cycle,
        cycle_start_s,
        cycle_end_s,
        max(halting_veh) as max_halting_veh,
        round(avg(halting_veh), 2) as mean_halting_veh,
        min(halting_veh) as min_halting_veh,
        min(halting_veh) = 0 as clears,
        count(*) as n_samples
    from in_cycle
    group by all
),

grouped as (
    select
        *,
        sum(case when clears then 1 else 0 end) over (
            partition by run_id, tls, approach order by cycle
            rows between unbounded preceding and current row
        ) as clear_group
    from per_cycle
),

final as (
    select
        run_id,
        tls,
        approach,
        cycle,
        cycle_start_s,
        cycle_end_s,
        max_halting_veh,
        mean_halting_veh,
        min_halting_veh,
        clears,
        case
            when clears then 0
            else
                row_number() over (
                    partition by run_id, tls, approach, clear_group order by cycle
                ) - case when clear_group > 0 then 1 else 0 end
        end as uncleared_streak,
        n_samples
    from grouped
)

select * from final
order by run_id, tls, approach, cycle
