-- viewer_first_t: the first recorded time of one run (its links for macro, else its steps)
-- inputs: links, steps
-- grain: one row
-- units: s
-- outputs: t0_s (s, null when the run has no rows)
-- notes: variables run_id, simulator.
with
final as (
    select
        case
            when cast(getvariable('simulator') as varchar) = 'macro'
                then (
                    select min(t) from links
                    where run_id = cast(getvariable('run_id') as varchar)
                )
            else (
                select min(t) from steps where run_id = cast(getvariable('run_id') as varchar)
            )
        end as t0_s
)

select * from final
