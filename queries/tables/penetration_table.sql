-- penetration_table: the penetration study's cells beside the equilibrium bound
-- inputs: penetration (queries/final/penetration.sql), equilibrium
--   (queries/final/equilibrium.sql)
-- grain: one row per penetration case and kind
-- units: vehicles in the counting window; veh/min (equilibrium)
-- outputs: experiment, kind, share (0-1), model, orderings, median (veh), q1 (veh), q3 (veh),
--   min (veh), max (veh), equilibrium_vpm (veh/min, free-flow equilibrium), link_capacity_vpm
--   (veh/min, the link's storage), bound_vpm (veh/min, the smaller of the two), seeds, case_id
-- notes: variable models (the models in the paper's order).
with
final as (
    select
        p.experiment,
        p.kind,
        p.share,
        p.model,
        p.orderings,
        p.median,
        p.q1,
        p.q3,
        p.min,
        p.max,
        e.flow_free_vpm as equilibrium_vpm,
        e.capacity_vpm as link_capacity_vpm,
        e.flow_vpm as bound_vpm,
        p.seeds,
        p.case_id
    from penetration as p
    left join equilibrium as e
        on
            e.experiment = p.experiment
            and e.kind = p.kind
            and round(e.share * 100) = round(p.share * 100)
)

select * from final
order by experiment, kind, share, list_position(cast(getvariable('models') as varchar[]), model)
