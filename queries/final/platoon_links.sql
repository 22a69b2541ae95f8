-- platoon_links: mean travel time with platooning on the base ("P") versus the extra ("(P)")
--   links, laid out as the paper's Table 7
-- inputs: runs (simulator = 'sumo', kind = 'cacc', share > 0; config_json $.platoon_links),
--   route_trips (the view of queries/intermediate/route_trips.sql)
-- grain: one row per scenario x car-following model x context x CACC share x vehicle class
--   (ordinary, cacc, all); context_id is the configuration less the axes (seed, share,
--   platoon_links), so other configurations are rows of their own, never averaged in
-- units: seconds; share in percent; counts in runs
-- outputs: scenario, model, context_id, share_pct (%), class, a_base_s (s), a_extra_s (s),
--   b_base_s (s), b_extra_s (s), a_base_delay_s (s), a_extra_delay_s (s), b_base_delay_s (s),
--   b_extra_delay_s (s), n_runs_base, n_runs_extra
-- Travel time and insertion delay as in travel_times.sql (arrive minus insertion; insertion minus
-- scheduled depart); per run the mean over arrived vehicles, then the mean over runs (seeds).
-- Runs with an explicit edge list as platoon links are left out.
with sumo_runs as (
    select
        run_id,
        scenario,
        model,
        config_context(config_json, ['seed', 'share', 'platoon_links']) as context_id,
        cast(round(share * 100) as integer) as share_pct,
        json_extract_string(config_json, '$.platoon_links') as links
    from runs
    where simulator = 'sumo' and kind = 'cacc' and share > 0
),

classed as (
    -- arrived A/B vehicles in their class and in 'all': queries/intermediate/route_trips.sql
    select
        run_id,
        route,
        case when class = 'equipped' then 'cacc' else class end as class,
        travel_s,
        delay_s
    from route_trips
),

per_run as (
    select
        r.scenario,
        r.model,
        r.context_id,
        r.share_pct,
        r.links,
        r.run_id,
        c.route,
        c.class,
        avg(c.travel_s) as travel_s,
        avg(c.delay_s) as delay_s
    from classed as c
    inner join sumo_runs as r on r.run_id = c.run_id
    where r.links in ('base', 'extra')
    group by all
),

final as (
    select
        scenario,
        model,
        context_id,
        share_pct,
        class,
        round(avg(travel_s) filter (where route = 'A' and links = 'base'), 1) as a_base_s,
        round(avg(travel_s) filter (where route = 'A' and links = 'extra'), 1) as a_extra_s,
        round(avg(travel_s) filter (where route = 'B' and links = 'base'), 1) as b_base_s,
        round(avg(travel_s) filter (where route = 'B' and links = 'extra'), 1) as b_extra_s,
        round(avg(delay_s) filter (where route = 'A' and links = 'base'), 1) as a_base_delay_s,
        round(avg(delay_s) filter (where route = 'A' and links = 'extra'), 1) as a_extra_delay_s,
        round(avg(delay_s) filter (where route = 'B' and links = 'base'), 1) as b_base_delay_s,
        round(avg(delay_s) filter (where route = 'B' and links = 'extra'), 1) as b_extra_delay_s,
        count(distinct run_id) filter (where links = 'base') as n_runs_base,
        count(distinct run_id) filter (where links = 'extra') as n_runs_extra
    from per_run
    group by scenario, model, context_id, share_pct, class
)

select * from final
order by
    scenario,
    model,
    context_id,
    share_pct,
    case class when 'ordinary' then 0 when 'cacc' then 1 else 2 end
