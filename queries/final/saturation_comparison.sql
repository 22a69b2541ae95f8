-- saturation_comparison: one real intersection's discharge beside the simulated models'
-- inputs: hires_discharge (the view of queries/intermediate/hires_discharge.sql),
--   saturation (the view of queries/final/saturation.sql), runs
-- grain: one row per run: field logs and SUMO runs pooled over their stop-bar presence
--   detectors; micro runs per their stop-bar detector (saturation.sql)
-- units: seconds, vehicles per hour per lane
-- outputs: run_id, simulator, experiment, model, a_max (m/s2), kind, share, method
--   (stop-bar presence off events, or the micro model's detector crossings), n_cycles,
--   n_saturated_headways, saturation_headway_s (s), saturation_flow_veh_per_h
--   (veh/h/lane), start_up_lost_time_s (s)
-- notes: see docs/atspm.md. A field log or SUMO run: the headways of hires_discharge.sql
--   over every saturated green of every stop-bar presence detector of the run, pooled (the
--   mean of positions >= saturation_from_position; lost time from the pooled mean per
--   position); micro runs: saturation.sql's numbers of their detector. Macro runs have no
--   vehicles to time and give no row.
-- tunables: hires_discharge_max_headway_s (4), discharge_max_headway_s (10),
--   saturation_from_position (5), lost_time_positions (4)
with
params as (
    select
        cast(coalesce(getvariable('saturation_from_position'), 5) as bigint) as from_position,
        cast(coalesce(getvariable('lost_time_positions'), 4) as bigint) as lost_positions
),

headways as materialized (
    -- the discharge once (a view read twice is computed twice)
    select * from hires_discharge
),

per_position as (
    select run_id, position, avg(headway_s) as mean_headway_s
    from headways
    group by run_id, position
),

pooled as (
    select
        h.run_id,
        count(distinct (h.device, h.phase, h.detector, h.cycle)) as n_cycles,
        count(*) filter (where h.position >= p.from_position) as n_saturated_headways,
        avg(h.headway_s) filter (where h.position >= p.from_position) as saturation_headway_s
    from headways as h
    cross join params as p
    group by h.run_id
),

start_up as (
    select pp.run_id, count(*) as n_positions, sum(pp.mean_headway_s) as start_up_s
    from per_position as pp
    cross join params as p
    where pp.position <= p.lost_positions
    group by pp.run_id
),

presence_rows as (
    select
        o.run_id,
        r.simulator,
        r.experiment,
        r.model,
        r.a_max,
        r.kind,
        r.share,
        'stop-bar presence' as method,
        o.n_cycles,
        o.n_saturated_headways,
        o.saturation_headway_s,
        3600.0 / nullif(o.saturation_headway_s, 0) as saturation_flow_veh_per_h,
        case when u.n_positions = p.lost_positions
            then u.start_up_s - p.lost_positions * o.saturation_headway_s
        end as start_up_lost_time_s
    from pooled as o
    cross join params as p
    inner join runs as r on o.run_id = r.run_id
    left join start_up as u on o.run_id = u.run_id
),

micro_rows as (
    select
        run_id,
        simulator,
        experiment,
        model,
        a_max,
        kind,
        share,
        'detector crossings' as method,
        n_cycles,
        n_saturated_headways,
        saturation_headway_s,
        saturation_flow_veh_per_h,
        start_up_lost_time_s
    from saturation
    where simulator = 'micro'
),

final as (
    select * from presence_rows
    union all
    select * from micro_rows
)

select * from final
order by simulator, experiment, model, a_max, kind, share, run_id
