-- throughput_by_share: median and quartiles of veh/min per (experiment, model, kind, share)
-- inputs: penetration (queries/final/penetration.sql)
-- grain: one row per penetration case at one a_max (random placements and the share-0 case)
-- units: veh/min
-- outputs: experiment, model, kind, share (0-1), median_veh_per_min (veh/min),
--   q1_veh_per_min (veh/min), q3_veh_per_min (veh/min), orderings (n of the statistics),
--   cases_in_cell (a figure draws one case per cell)
-- notes: variable a_max (m/s^2).
with
chosen as (
    select *
    from penetration
    where
        abs(a_max - cast(getvariable('a_max') as double)) < 1e-9
        and (placement = 'random' or share = 0)
),

final as (
    select
        experiment,
        model,
        kind,
        share,
        median * 60.0 / window_s as median_veh_per_min,
        q1 * 60.0 / window_s as q1_veh_per_min,
        q3 * 60.0 / window_s as q3_veh_per_min,
        orderings,
        count(*) over (partition by experiment, model, kind, share) as cases_in_cell
    from chosen
)

select * from final
order by experiment, model, kind, share
