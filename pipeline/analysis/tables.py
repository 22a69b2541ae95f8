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
from pipeline.sql.loader import run_metric, run_query


def _paper_table3() -> list[dict[str, object]]:
    """The paper's Table 3 as records, the ``paper_table3`` variable of the table queries."""
    return [
        {"a_max": k[0], "experiment": k[1], "model": k[2], "paper": v}
        for k, v in paper.TABLE3.items()
    ]


def _paper_table6() -> list[dict[str, object]]:
    """The paper's Table 6 as records (its class "[C]ACC" as ours, "equipped"): the
    ``paper_table6`` variable of ``queries/tables/table6_beside_paper.sql``."""
    names = {"ordinary": "ordinary", "[C]ACC": "equipped", "all": "all"}
    return [
        {"share_pct": share, "class": names[cls], "a_acc": v[0], "a_cacc": v[1],
         "b_acc": v[2], "b_cacc": v[3]}
        for (share, cls), v in paper.TABLE6.items()
    ]  # fmt: skip


def _paper_table7() -> list[dict[str, object]]:
    """The paper's Table 7 as records (its "original" links as ours, base; "additional" as
    extra; "[C]ACC" as cacc): the ``paper_table7`` variable of its beside-paper query."""
    names = {"ordinary": "ordinary", "[C]ACC": "cacc", "all": "all"}
    return [
        {"share_pct": share, "class": names[cls], "a_base": v[0], "a_extra": v[1],
         "b_base": v[2], "b_extra": v[3]}
        for (share, cls), v in paper.TABLE7.items()
    ]  # fmt: skip


def table3(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """Table 3 from a catalog over the ``table3`` study (``queries/tables/table3.sql``)."""
    return run_query(
        con,
        "table3",
        variables={"paper_table3": _paper_table3(), "models": list(paper.MODELS)},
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
    return run_query(con, "penetration_table", variables={"models": list(paper.MODELS)})


def ordering_table(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """The ordering table from a catalog over one ordering study."""
    return run_query(con, "ordering_table", variables={"models": list(paper.MODELS)})


def macro_table(con: duckdb.DuckDBPyConnection, study_id: str = "macro") -> pa.Table:
    """Micro vs macro from a catalog over the ``macro`` study: each cell is the one batch
    whose role in the study says what it is (``default/...``, ``paper_literal/...``,
    ``micro/...``)."""
    return run_query(
        con,
        "macro_table",
        variables={
            "study_id": study_id,
            "paper_table3": _paper_table3(),
            "models": list(paper.MODELS),
        },
    )


def arterial_tables(con: duckdb.DuckDBPyConnection) -> dict[str, pa.Table]:
    """Tables 6 and 7, the spread, the bottleneck test, the paired differences and the
    verdicts from a catalog over one arterial study."""
    from pipeline.analysis import mechanism, paired

    out = _arterial_sql_tables(con)
    out["paired"] = paired.paired_intervals(con)
    out["verdicts"] = paired.verdicts(con)
    out["verdict_summary"] = paired.verdict_summary(out["verdicts"])
    out.update(mechanism.mechanism_tables(con))
    return out


def _arterial_sql_tables(con: duckdb.DuckDBPyConnection) -> dict[str, pa.Table]:
    """Tables 6 and 7 (the paper's layout, routes A and B, and the long form for any route
    grouping and class), the spread and the bottleneck test from a catalog over one study."""
    return {
        "table6_travel_times": run_metric(con, "travel_times"),
        "table7_platoon_links": run_metric(con, "platoon_links"),
        "table6_beside_paper": run_query(
            con, "table6_beside_paper", variables={"paper_table6": _paper_table6()}
        ),
        "table7_beside_paper": run_query(
            con, "table7_beside_paper", variables={"paper_table7": _paper_table7()}
        ),
        "route_travel_times": run_metric(con, "route_travel_times"),
        "route_platoon_links": run_metric(con, "route_platoon_links"),
        "spread": run_query(con, "arterial_spread"),
        "bottleneck": run_query(con, "bottleneck"),
        "signal_performance": run_query(con, "arterial_signal_performance"),
    }
