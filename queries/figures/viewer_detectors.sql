-- viewer_detectors: the detector crossings of one run, for the recording
-- inputs: events (kind = 'detector')
-- grain: one row per crossing of the run
-- units: t s, v m/s, gap m
-- outputs: source, t (s), veh_id, vtype, v (m/s), gap (m)
-- notes: variable run_id.
with
final as (
    select source, t, veh_id, vtype, v, gap
    from events
    where run_id = cast(getvariable('run_id') as varchar) and kind = 'detector'
)

select * from final
order by source, t
