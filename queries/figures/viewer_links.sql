-- viewer_links: the macro fields of one run, for the recording
-- inputs: links
-- grain: one row per (t, link) of the run
-- units: t s, x m, rho veh/m, V m/s, f veh/s
-- outputs: t (s), link, x (m), rho (veh/m), V (m/s), f (veh/s)
-- notes: variable run_id.
with
final as (
    select t, link, x, rho, "V", f
    from links
    where run_id = cast(getvariable('run_id') as varchar)
)

select * from final
order by t, link
