-- saturation_pairs: saturation headway at the stop-bar detectors by leader pair (the crossing
--   vehicle's type behind its leader's type), per case over its seeds
-- inputs: discharge_headways (the view of queries/intermediate/discharge_headways.sql),
--   run_arms (the view of queries/intermediate/run_arms.sql)
-- grain: one row per case_id x leader_vtype x vtype (detectors pooled)
-- units: seconds; vehicles per hour per lane
-- outputs: scenario, context_id, case_id, arm, platoon_links (the config's value: base,
--   extra, none or an edge list), share_pct (%), leader_vtype, vtype, n_runs,
--   n_headways, saturation_headway_s (s), sd_headway_s (s), saturation_flow_veh_per_h
--   (veh/h/lane)
-- notes: as saturation.sql (the HCM rule), only headways of queue positions >=
--   saturation_from_position (default 5) count: the start-up headways are left out, and
--   position >= 5 always has a leader. Every stop-bar detector and cycle of the case's runs is
--   pooled; leader_vtype is the type of the vehicle that crossed the same detector just before
--   (discharge_headways.sql). saturation_flow_veh_per_h = 3600 / saturation_headway_s.
-- tunables: saturation_from_position (5), discharge_max_headway_s (10)
with
headways as (
    select a.scenario, a.context_id, a.case_id, a.arm, a.platoon_links, a.share_pct, h.run_id,
        h.vtype,
        h.leader_vtype, h.headway_s
    from discharge_headways as h
    inner join run_arms as a on a.run_id = h.run_id
    where h.position >= coalesce(getvariable('saturation_from_position'), 5)
),

final as (
    select
        scenario,
        context_id,
        case_id,
        arm,
        platoon_links,
        share_pct,
        leader_vtype,
        vtype,
        count(distinct run_id) as n_runs,
        count(*) as n_headways,
        round(avg(headway_s), 3) as saturation_headway_s,
        round(stddev_samp(headway_s), 3) as sd_headway_s,
        round(3600.0 / avg(headway_s), 0) as saturation_flow_veh_per_h
    from headways
    group by all
)

select * from final
order by scenario, context_id, share_pct, arm, case_id, leader_vtype, vtype
