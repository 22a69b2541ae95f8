-- run_arms: each run's arm of a study (share, platoon links, context), THE rule of every file
--   that tells base from extra links or pairs runs
-- inputs: runs (kind, share, seed, case_id, config_json $.platoon_links)
-- grain: one row per run_id
-- units: share in percent
-- outputs: run_id, simulator, scenario, model, case_id, seed, kind, share_pct (%),
--   platoon_links (the config's value as text: base, extra, none, auto, or the JSON list of
--   an explicit edge list; null when the config has none), platoon_edges (the explicit edge
--   list, else null), links (base, extra or none), arm (none, acc, cacc_base, cacc_extra,
--   cacc_none), context_id (12 hex digits)
-- notes: links is where a run's CACC vehicles may platoon: 'none' for a run without CACC
--   vehicles (ACC, or share 0, whatever its config says); for a CACC run its platoon_links,
--   where 'base' and 'extra' are the paper's "P" and "(P)" links, 'none' no platoons, and an
--   EXPLICIT EDGE LIST (a user's, or the automatic choice of the most saturated approaches)
--   counts as 'base': it is the study's one set of platoon links (the list itself is in
--   platoon_edges). A CACC config without the field counts as 'base', SumoConfig's default.
--   arm: 'none' (share 0: no equipped vehicle), 'acc', 'cacc_base', 'cacc_extra' or
--   'cacc_none' (CACC without platoon links, which no comparison pairs).
--   context_id is the configuration less the study's axes (seed, share, kind,
--   platoon_links): runs of other durations, demand or vehicle parameters have other
--   contexts and are never averaged or paired together.
with
raw as (
    select
        run_id,
        simulator,
        scenario,
        model,
        case_id,
        seed,
        kind,
        share,
        cast(round(share * 100) as integer) as share_pct,
        json_extract_string(config_json, '$.platoon_links') as platoon_links,
        case
            when json_type(config_json, '$.platoon_links') = 'ARRAY'
                then json_extract_string(config_json, '$.platoon_links')
        end as platoon_edges,
        config_context(config_json, ['seed', 'share', 'kind', 'platoon_links']) as context_id
    from runs
),

linked as (
    select
        *,
        case
            when kind is distinct from 'cacc' or coalesce(share, 0) = 0 then 'none'
            when platoon_links in ('extra', 'none') then platoon_links
            else 'base'
        end as links
    from raw
),

final as (
    select
        run_id,
        simulator,
        scenario,
        model,
        case_id,
        seed,
        kind,
        share_pct,
        platoon_links,
        platoon_edges,
        links,
        case
            when coalesce(share, 0) = 0 then 'none'
            when kind = 'acc' then 'acc'
            else 'cacc_' || links
        end as arm,
        context_id
    from linked
)

select * from final
order by run_id
