-- signal_links: every signal state of every run, one row per signal link (state letter), with
--   the approach edge of the link; THE rule of which links define an approach's greens
-- inputs: events (kind = 'signal': source = signal id, detail 'phase=0;state=GGyr;...;links=
--   e1,e1,e2,e3': the approach edge of each state letter)
-- grain: one row per run x signal change x link of that signal
-- units: seconds
-- outputs: run_id, tls, t (s), state (the signal's whole state string), approach (edge id),
--   idx (the link's 1-based position in state)
-- notes: a link that is G, g, y or Y in every signal state of the run (a right turn on a
--   permanent green arrow) never ends its approach's green, so it is left out when another
--   link of the approach closes (an approach whose links never close keeps them all).
--   queue_lengths.sql and approach_cycles.sql read their approaches' greens from here.
with
signal_events as (
    select
        run_id,
        source as tls,
        t,
        regexp_extract(detail, '(^|;)state=([^;]*)', 2) as state,
        string_split(regexp_extract(detail, '(^|;)links=([^;]*)', 2), ',') as links
    from events
    where kind = 'signal' and detail like '%links=%'
),

link_states as (
    select run_id, tls, t, state, unnest(links) as approach, generate_subscripts(links, 1) as idx
    from signal_events
),

link_openness as (
    select
        *,
        bool_and(substring(state, idx, 1) in ('G', 'g', 'y', 'Y')) over (
            partition by run_id, tls, idx
        ) as always_open
    from link_states
),

final as (
    select run_id, tls, t, state, approach, idx
    from link_openness
    where approach <> ''
    qualify not always_open or bool_and(always_open) over (partition by run_id, tls, approach)
)

select * from final
order by run_id, tls, t, idx
