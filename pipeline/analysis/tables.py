"""The tables of each study, read from a catalog restricted to that study, and the
paper's published numbers they are shown beside (from ``pipeline.analysis.paper``).

Each function takes a DuckDB connection whose views hold exactly one study's runs
(``open_catalog(data_dir, study=...)``) and returns an Arrow table; the sentences that state
a result (``table3_note``) are computed from the table they describe. Nothing here runs a
simulation: ``pipeline.studies`` runs the studies, the CLI, figures and report read them.
"""

from __future__ import annotations

import duckdb
import pyarrow as pa

from pipeline.analysis import paper
from pipeline.sql.loader import run_sql


def table3(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """Table 3 from a catalog over the ``table3`` study."""
    _register_paper_table3(con)
    return run_sql(
        con,
        """
        select r.a_max, r.experiment, r.model, t.vehicles as ours, p.paper,
               t.vehicles = p.paper as match, t.last_in_window_s, t.first_after_window_s,
               r.run_id
        from throughput t
        join runs r using (run_id)
        join _paper_table3 p using (a_max, experiment, model)
        where t.detector = 'x0'
        order by r.a_max, r.experiment, list_position($models, r.model)
        """,
        params={"models": list(paper.MODELS)},
    )


def _register_paper_table3(con: duckdb.DuckDBPyConnection) -> None:
    con.register(
        "_paper_table3",
        pa.table(
            {
                "a_max": [k[0] for k in paper.TABLE3],
                "experiment": [k[1] for k in paper.TABLE3],
                "model": [k[2] for k in paper.TABLE3],
                "paper": list(paper.TABLE3.values()),
            }
        ),
    )


def table3_note(table: pa.Table) -> str:
    """The sentence under Table 3, computed from the table it describes."""
    rows = table.to_pylist()
    n_match = sum(1 for r in rows if r["match"])
    text = f"{n_match} of {len(rows)} cells equal the paper."
    for r in rows:
        if r["match"]:
            continue
        after = r["first_after_window_s"]
        last = r["last_in_window_s"]
        if r["ours"] < r["paper"] and after is not None:
            why = f"the next vehicle crosses at {after:.2f} s, after the 60 s window"
        elif r["ours"] > r["paper"] and last is not None:
            why = f"our last counted vehicle crosses at {last:.2f} s"
        else:
            why = "see first_after_window_s"
        text += (
            f" {r['model'].capitalize()}, {r['experiment'].replace('_', ' ')}, a_max "
            f"{r['a_max']:g}: {r['ours']} where the paper prints {r['paper']} ({why})."
        )
    close = [
        r for r in rows
        if (r["first_after_window_s"] is not None and r["first_after_window_s"] - 60 < 0.5)
        or (r["last_in_window_s"] is not None and 60 - r["last_in_window_s"] < 0.5)
    ]  # fmt: skip
    if close:
        text += (
            f" {len(close)} cell(s) have a crossing within 0.5 s of the 60 s cut-off, where a "
            "small change of convention moves a count by one."
        )
    return text


def penetration_table(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """The penetration table from a catalog over one penetration study."""
    return run_sql(
        con,
        """
        select p.experiment, p.kind, p.share, p.model, p.orderings, p.median, p.q1, p.q3,
               p.min, p.max, e.flow_free_vpm as equilibrium_vpm,
               e.capacity_vpm as link_capacity_vpm, e.flow_vpm as bound_vpm, p.seeds,
               p.case_id
        from penetration p
        left join equilibrium e
          on e.experiment = p.experiment and e.kind = p.kind
         and round(e.share * 100) = round(p.share * 100)
        order by p.experiment, p.kind, p.share,
                 list_position($models, p.model)
        """,
        params={"models": list(paper.MODELS)},
    )


def ordering_table(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """The ordering table from a catalog over one ordering study."""
    return run_sql(
        con,
        """
        with p as (select * from penetration where share > 0),
        base as (select experiment, model, median as baseline from penetration
                 where share = 0 and kind = 'acc'),
        wide as (
            select experiment, model, kind, share,
                max(median) filter (where placement = 'head') as head,
                max(median) filter (where placement = 'tail') as tail,
                max(median) filter (where placement = 'interleave') as interleave,
                max(median) filter (where placement = 'random') as random_median,
                max(q1) filter (where placement = 'random') as random_q1,
                max(q3) filter (where placement = 'random') as random_q3
            from p group by all
        ),
        checks as (
            select w.*, b.baseline,
                -- the paper: 25 % at the head beats 50 % at the tail
                (select h.head from wide h where h.experiment = w.experiment
                   and h.model = w.model and h.kind = w.kind and h.share = 0.25)
                > (select t.tail from wide t where t.experiment = w.experiment
                   and t.model = w.model and t.kind = w.kind and t.share = 0.5)
                    as head25_beats_tail50,
                -- the paper: interleaved CACC gains nothing over interleaved ACC
                w.interleave - (select a.interleave from wide a where a.experiment = w.experiment
                   and a.model = w.model and a.kind = 'acc' and a.share = w.share)
                    as interleave_gain_over_acc
            from wide w join base b using (experiment, model)
        )
        select * from checks
        order by experiment, list_position($models, model), kind, share
        """,
        params={"models": list(paper.MODELS)},
    )


def macro_table(con: duckdb.DuckDBPyConnection, study_id: str = "macro") -> pa.Table:
    """Micro vs macro from a catalog over the ``macro`` study: each cell is the one batch
    whose role in the study says what it is (``default/...``, ``paper_literal/...``,
    ``micro/...``)."""
    _register_paper_table3(con)
    return run_sql(
        con,
        """
        with roles as (
            select batch_id, split_part(role, '/', 1) as variant
            from study_batches where study_id = $study_id
        ),
        micro as (
            select r.model, r.a_max, t.vehicles
            from throughput t join runs r using (run_id) join roles using (batch_id)
            where roles.variant = 'micro' and t.detector = 'x0'
        ),
        macro as (
            select r.model, r.a_max,
                max(m.vehicles) filter (where roles.variant = 'default') as macro_default,
                max(m.vehicles) filter (where roles.variant = 'paper_literal')
                    as macro_paper_literal,
                count(*) as n_runs
            from macro_throughput m join runs r using (run_id) join roles using (batch_id)
            group by all
        )
        select m.model, m.a_max, p.paper as paper_micro, m.vehicles as micro,
               c.macro_default, c.macro_paper_literal,
               c.macro_default - m.vehicles as default_minus_micro
        from micro m
        join macro c using (model, a_max)
        join _paper_table3 p on p.model = m.model and p.a_max = m.a_max
         and p.experiment = 'red_light'
        order by m.a_max, list_position($models, m.model)
        """,
        params={"study_id": study_id, "models": list(paper.MODELS)},
    )


def arterial_tables(con: duckdb.DuckDBPyConnection) -> dict[str, pa.Table]:
    """Tables 6 and 7, the spread, the bottleneck test, the paired differences and the
    verdicts from a catalog over one arterial study."""
    from pipeline.analysis import paired

    out = _arterial_sql_tables(con)
    out["paired"] = paired.paired_intervals(con)
    out["verdicts"] = paired.verdicts(con)
    out["verdict_summary"] = paired.verdict_summary(out["verdicts"])
    return out


def _arterial_sql_tables(con: duckdb.DuckDBPyConnection) -> dict[str, pa.Table]:
    """Tables 6 and 7, the spread and the bottleneck test from a catalog over one study."""
    return {
        "table6_travel_times": run_sql(con, "select * from travel_times"),
        "table7_platoon_links": run_sql(con, "select * from platoon_links"),
        "spread": run_sql(
            con,
            "select * from travel_time_spread where class = 'all' and route in ('A', 'B')",
        ),
        "bottleneck": run_sql(
            con,
            """
            select r.kind, cast(round(r.share * 100) as integer) as share_pct,
                   coalesce(json_extract_string(r.config_json, '$.platoon_links'), 'none')
                       as links,
                   q.tls, q.approach, count(distinct q.run_id) as runs, count(*) as cycles,
                   avg(case when q.clears then 1.0 else 0.0 end) as share_cleared,
                   max(q.uncleared_streak) as longest_uncleared_streak,
                   max(q.max_halting_veh) as max_halting_veh
            from queue_lengths q join runs r using (run_id)
            group by all
            having avg(case when q.clears then 1.0 else 0.0 end) < 1
            order by kind, share_pct, links, share_cleared
            """,
        ),
    }
