-- platoon_followers_have_leaders: a platoon follower has its platoon's leader in the same step
-- inputs: steps
-- grain: one row per follower steps row without a leader row (run_id, veh_id, t)
-- units: t s
-- outputs: run_id, veh_id, t (s), platoon_id
with final as (
    select f.run_id, f.veh_id, f.t, f.platoon_id
    from steps as f
    where f.platoon_role = 'follower' and not exists (
        select 1
        from steps as l
        where
            l.run_id = f.run_id and l.t = f.t and l.platoon_id = f.platoon_id
            and l.platoon_role = 'leader'
    )
)

select * from final
order by run_id, veh_id, t
