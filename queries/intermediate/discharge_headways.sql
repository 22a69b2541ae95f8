-- discharge_headways: headway of every queued vehicle crossing a stop-bar detector after green
-- inputs: events (kind 'detector'; kind 'signal'), run_windows (the counting window:
--   queries/intermediate/run_windows.sql)
-- grain: one row per (run_id, detector, cycle, position): one vehicle of one cycle's
--   discharging queue
-- units: seconds, metres, m/s; position 1 is the first vehicle to cross after the start of green
-- outputs: run_id, case_id, detector, cycle (1-based), green_start_s (s), cycle_end_s (s),
--   position (1-based), veh_id (text), vtype, leader_vtype (type of the vehicle crossing just
--   before, 'none' for position 1), t_s (s), time_since_green_s (s), headway_s (s),
--   v_m_per_s (m/s), gap_m (m)
-- notes: see docs/analytics.md.
--   green onsets: changes to green of the detector's signal. A signal's state is its event's
--     detail, or the 'state=' field of it (SUMO: 'phase=0;state=GGrr;in=..'): green if it has
--     a 'G' or 'g' (so 'green'), else yellow if it has a 'y' or 'Y', else red. The detector's
--     signal, first found first used: (1) its own letters of a SUMO signal, when its detector
--     events' detail names 'tls=<signal>' and either 'links=<i,j>' (the signal's link indices
--     of its lane) or 'edge=<approach>' matched against the signal events' 'links=' (the
--     approach edge of each letter), or (2) 'signal' events whose source is the detector
--     id; else (3) the run's main signal (discharge_signal, 'signal_1' = the micro model's
--     first signal). A run
--     without any signal event has one green at count_window_start_s; a detector of a
--     signalled run with none of (1)-(3) gets no rows.
--   a cycle runs from its green onset to the first red after it, the next green or the end of
--     the counting window (crossings with start <= t < end), whichever comes first.
--   headway_s of position 1 is measured from the start of green; of position n > 1 from the
--     crossing of position n - 1 of the same cycle.
--   the queue's discharge ends at the first headway longer than discharge_max_headway_s.
-- tunables: discharge_max_headway_s (10), discharge_signal ('signal_1')
with
params as (
    select
        cast(coalesce(getvariable('discharge_max_headway_s'), 10) as double) as max_headway_s,
        cast(coalesce(getvariable('discharge_signal'), 'signal_1') as varchar) as main_signal
),

windows as (
    select run_id, case_id, window_start_s, window_end_s from run_windows
),

crossings as (
    select run_id, source as detector, t, cast(veh_id as varchar) as veh_id, vtype, v, gap
    from events
    where kind = 'detector'
),

signal_texts as (
    -- SUMO signal events carry 'phase=..;state=GGrr;in=..': the state is the letters
    select
        run_id,
        source as signal_id,
        t,
        coalesce(nullif(regexp_extract(detail, '(^|;)state=([^;]+)', 2), ''), detail) as state_text
    from events
    where kind = 'signal'
),

signal_link_edges as (
    -- SUMO signal events list the approach edge of each letter of the state:
    -- 'phase=0;state=GGrr;in=..;links=m1,m1,c1,c2' (link index 0-based)
    select distinct
        run_id,
        signal_id,
        link_index,
        link_edges[link_index + 1] as in_edge
    from (
        select
            run_id,
            signal_id,
            link_edges,
            unnest(range(len(link_edges))) as link_index
        from (
            select distinct
                run_id,
                source as signal_id,
                string_split(regexp_extract(detail, '(^|;)links=([^;]+)', 2), ',') as link_edges
            from events
            where kind = 'signal' and detail like '%links=%'
        )
    )
),

detector_details as (
    select distinct
        run_id,
        source as detector,
        regexp_extract(detail, '(^|;)tls=([^;]+)', 2) as signal_id,
        regexp_extract(detail, '(^|;)edge=([^;]+)', 2) as edge,
        regexp_extract(detail, '(^|;)links=([0-9,]*[0-9])', 2) as links
    from events
    where kind = 'detector' and detail like '%tls=%'
),

detector_links as (
    -- a detector whose detail names its signal ('tls=J2') follows its own letters of that
    -- signal's state: those of the link indices in its detail ('links=3,4'), else those
    -- whose approach edge (the signal's 'links=') is the detector's 'edge='
    select distinct
        run_id,
        detector,
        signal_id,
        cast(unnest(string_split(links, ',')) as integer) as link_index
    from detector_details
    where signal_id <> '' and links <> ''
    union
    select d.run_id, d.detector, d.signal_id, e.link_index
    from detector_details as d
    inner join signal_link_edges as e
        on d.run_id = e.run_id and d.signal_id = e.signal_id and d.edge = e.in_edge
    where d.signal_id <> '' and d.links = '' and d.edge <> ''
),

lane_texts as (
    select
        l.run_id,
        l.detector as signal_id,
        s.t,
        string_agg(substr(s.state_text, l.link_index + 1, 1), '' order by l.link_index)
            as state_text
    from detector_links as l
    inner join signal_texts as s on l.run_id = s.run_id and l.signal_id = s.signal_id
    group by l.run_id, l.detector, s.t
),

signal_states as (
    select
        run_id,
        signal_id,
        t,
        case
            when regexp_matches(state_text, '[Gg]') then 'green'
            when regexp_matches(state_text, '[Yy]') then 'yellow'
            else 'red'
        end as state
    from (
        select * from signal_texts
        union all
        select * from lane_texts
    )
),

signal_changes as (
    select
        *,
        lag(state) over (partition by run_id, signal_id order by t) as previous_state
    from signal_states
),

detectors as (
    select distinct run_id, detector from crossings
),

signal_sources as (
    select distinct run_id, signal_id from signal_states
),

detector_signals as (
    -- the signal stream each detector follows: its own (lane letters or source = detector
    -- id), else the run's main signal (discharge_signal), else none; runs without any signal
    -- event get their green from the counting window (unsignalled_onsets)
    select
        d.run_id,
        d.detector,
        coalesce(own.signal_id, main.signal_id) as signal_id
    from detectors as d
    left join signal_sources as own
        on d.run_id = own.run_id and d.detector = own.signal_id
    left join (
        select s.run_id, s.signal_id
        from signal_sources as s
        inner join params as p on s.signal_id = p.main_signal
    ) as main
        on d.run_id = main.run_id
),

signalled_onsets as (
    select ds.run_id, ds.detector, c.t as green_start_s
    from detector_signals as ds
    inner join signal_changes as c on ds.run_id = c.run_id and ds.signal_id = c.signal_id
    where c.state = 'green' and c.previous_state is distinct from 'green'
),

red_onsets as (
    select ds.run_id, ds.detector, c.t as red_start_s
    from detector_signals as ds
    inner join signal_changes as c on ds.run_id = c.run_id and ds.signal_id = c.signal_id
    where c.state = 'red' and c.previous_state is distinct from 'red'
),

unsignalled_onsets as (
    select d.run_id, d.detector, w.window_start_s as green_start_s
    from detectors as d
    inner join windows as w on d.run_id = w.run_id
    where d.run_id not in (select distinct run_id from signal_states)
),

onsets as (
    select
        o.run_id,
        o.detector,
        o.green_start_s,
        lead(o.green_start_s) over (
            partition by o.run_id, o.detector order by o.green_start_s
        ) as next_green_s
    from (
        select * from signalled_onsets
        union all
        select * from unsignalled_onsets
    ) as o
),

cycles as (
    select
        o.run_id,
        w.case_id,
        o.detector,
        o.green_start_s,
        least(
            coalesce(o.next_green_s, 'infinity'::double),
            coalesce(min(r.red_start_s), 'infinity'::double),
            w.window_end_s
        ) as cycle_end_s
    from onsets as o
    inner join windows as w on o.run_id = w.run_id
    left join red_onsets as r
        on o.run_id = r.run_id and o.detector = r.detector and r.red_start_s > o.green_start_s
    where o.green_start_s >= w.window_start_s and o.green_start_s < w.window_end_s
    group by o.run_id, w.case_id, o.detector, o.green_start_s, o.next_green_s, w.window_end_s
),

numbered_cycles as (
    select
        *,
        row_number() over (partition by run_id, detector order by green_start_s) as cycle
    from cycles
),

cycle_crossings as (
    select
        c.run_id,
        c.case_id,
        c.detector,
        c.cycle,
        c.green_start_s,
        c.cycle_end_s,
        x.veh_id,
        x.vtype,
        x.t,
        x.v,
        x.gap,
        row_number() over (
            partition by c.run_id, c.detector, c.cycle order by x.t, x.veh_id
        ) as position
    from numbered_cycles as c
    inner join crossings as x
        on
            c.run_id = x.run_id
            and c.detector = x.detector
            and x.t >= c.green_start_s
            and x.t < c.cycle_end_s
),

with_headways as (
    select
        *,
        t - coalesce(
            lag(t) over (partition by run_id, detector, cycle order by position), green_start_s
        ) as headway_s,
        lag(vtype) over (partition by run_id, detector, cycle order by position) as leader_vtype
    from cycle_crossings
),

discharging as (
    select
        h.*,
        sum(case when h.headway_s > p.max_headway_s then 1 else 0 end) over (
            partition by h.run_id, h.detector, h.cycle
            order by h.position
            rows between unbounded preceding and current row
        ) as n_long_headways
    from with_headways as h
    cross join params as p
),

final as (
    select
        run_id,
        case_id,
        detector,
        cycle,
        green_start_s,
        cycle_end_s,
        position,
        veh_id,
        vtype,
        coalesce(leader_vtype, 'none') as leader_vtype,
        t as t_s,
        t - green_start_s as time_since_green_s,
        headway_s,
        v as v_m_per_s,
        gap as gap_m
    from discharging
    where n_long_headways = 0
)

select * from final
order by run_id, detector, cycle, position
