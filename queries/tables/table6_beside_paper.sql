-- table6_beside_paper: Table 6 of this study beside the paper's Table 6, cell by cell
-- inputs: travel_times (queries/final/travel_times.sql)
-- grain: one row per scenario x model x context x share x class of travel_times
-- units: seconds; share in percent; runs
-- outputs: scenario, model, context_id, share_pct (%), class, a_acc_s (s), paper_a_acc_s (s),
--   a_cacc_s (s), paper_a_cacc_s (s), b_acc_s (s), paper_b_acc_s (s), b_cacc_s (s),
--   paper_b_cacc_s (s), n_runs_acc, n_runs_cacc
-- notes: variable paper_table6: the paper's cells as a list of {share_pct, class, a_acc,
--   a_cacc, b_acc, b_cacc} (pipeline.analysis.paper.TABLE6, the paper's class "[C]ACC" as
--   ours "equipped"). The paper's 0 % row is its ordinary vehicles, which are all vehicles at
--   0 %: it stands beside our 0 % rows "ordinary" and "all". The paper's numbers are for the
--   authors' North Bethesda network (and were linearly rescaled by the authors' script, see
--   pipeline/errata.md); beside another scenario they are a reference for the trends only.
with
paper as (
    select p.*
    from (
        select unnest(
            cast(getvariable('paper_table6') as struct(
                share_pct integer, class varchar, a_acc double, a_cacc double, b_acc double,
                b_cacc double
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
        t.a_acc_s,
        p.a_acc as paper_a_acc_s,
        t.a_cacc_s,
        p.a_cacc as paper_a_cacc_s,
        t.b_acc_s,
        p.b_acc as paper_b_acc_s,
        t.b_cacc_s,
        p.b_cacc as paper_b_cacc_s,
        t.n_runs_acc,
        t.n_runs_cacc
    from travel_times as t
    left join paper as p
        on t.share_pct = p.share_pct
        and p.class = case when t.share_pct = 0 then 'ordinary' else t.class end
)

select * from final
order by
    scenario,
    model,
    context_id,
    share_pct,
    case class when 'ordinary' then 0 when 'equipped' then 1 else 2 end
