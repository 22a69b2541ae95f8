-- table7_beside_paper: Table 7 of this study beside the paper's Table 7, cell by cell
-- inputs: platoon_links (queries/final/platoon_links.sql)
-- grain: one row per scenario x model x context x share x class of platoon_links
-- units: seconds; share in percent; runs
-- outputs: scenario, model, context_id, share_pct (%), class, a_base_s (s), paper_a_base_s (s),
--   a_extra_s (s), paper_a_extra_s (s), b_base_s (s), paper_b_base_s (s), b_extra_s (s),
--   paper_b_extra_s (s), n_runs_base, n_runs_extra
-- notes: variable paper_table7: the paper's cells as a list of {share_pct, class, a_base,
--   a_extra, b_base, b_extra} (pipeline.analysis.paper.TABLE7: its "original" links are our
--   base links, its "additional" links our extra links, its class "[C]ACC" our "cacc"). The
--   paper's numbers are for the authors' North Bethesda network (rescaled by the authors'
--   script, see pipeline/errata.md); beside another scenario they are a reference only.
with
paper as (
    select p.*
    from (
        select unnest(
            cast(getvariable('paper_table7') as struct(
                share_pct integer, class varchar, a_base double, a_extra double,
                b_base double, b_extra double
            )[]),
            recursive := true
        )
    ) as p
),

final as (
    select
        t.scenario,
        t.model,
        t.context_id,
        t.share_pct,
        t.class,
        t.a_base_s,
        p.a_base as paper_a_base_s,
        t.a_extra_s,
        p.a_extra as paper_a_extra_s,
        t.b_base_s,
        p.b_base as paper_b_base_s,
        t.b_extra_s,
        p.b_extra as paper_b_extra_s,
        t.n_runs_base,
        t.n_runs_extra
    from platoon_links as t
    left join paper as p on t.share_pct = p.share_pct and t.class = p.class
)

select * from final
order by
    scenario,
    model,
    context_id,
    share_pct,
    case class when 'ordinary' then 0 when 'cacc' then 1 else 2 end
