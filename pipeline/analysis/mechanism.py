"""Why platooning does or does not help: the mechanism tables of an arterial study and the
sentences computed from them.

The tables are the views of ``queries/`` (each one SQL file, aggregated per case over its
seeds, never across configurations): ``segment_delays`` (where route A's and B's time goes,
per signal-to-signal segment), ``approach_service`` (vehicles served per green and the
share of greens whose queue clears, per signalized approach), ``platoon_participation``
(how many CACC vehicles on the platoon links join a platoon, platoon sizes, time as a
follower), ``saturation_pairs`` (saturation headway at the stop bars by leader pair) and
``auto_links_summary`` (the finder's links minus the base links, same seed), to which this
module adds the paired 95 % intervals (:mod:`pipeline.analysis.stats`).

:func:`why_sentences` turns them into a paragraph. Every number in it is a cell of one of
those tables, quoted with its n. The choices: the sentences compare the arms at the
*comparison share*, 50 % when the study has it (the paper's headline), else its highest
CACC share; "the bottleneck" of a route is the segment with the largest share of the route's
delay at 0 % (else at the comparison share, with ACC); a study with several contexts (other
durations or demand) is described per context.
"""

from __future__ import annotations

from typing import Any

import duckdb
import pyarrow as pa

from pipeline.analysis.stats import paired_interval
from pipeline.sql.loader import run_metric

VIEWS = (
    "segment_delays",
    "approach_service",
    "platoon_participation",
    "saturation_pairs",
    "auto_links_summary",
)
COMPARISON_SHARE_PCT = 50  # the paper's headline share

AUTO_SCHEMA = pa.schema(
    [
        ("scenario", pa.string()),
        ("context_id", pa.string()),
        ("share_pct", pa.int32()),
        ("auto_edges", pa.string()),
        ("route", pa.string()),
        ("vtype", pa.string()),
        ("n_seeds", pa.int64()),
        ("mean_base_s", pa.float64()),
        ("mean_auto_s", pa.float64()),
        ("mean_diff_s", pa.float64()),
        ("t_low_s", pa.float64()),
        ("t_high_s", pa.float64()),
        ("boot_low_s", pa.float64()),
        ("boot_high_s", pa.float64()),
    ]
)


def auto_links(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """``auto_links_summary`` with the paired t and bootstrap 95 % intervals of the mean
    same-seed difference (auto minus base links)."""
    out = []
    for g in run_metric(con, "auto_links_summary").to_pylist():
        iv = paired_interval(g["diffs_s"])
        keep = ("scenario", "context_id", "share_pct", "auto_edges", "route", "vtype",
                "n_seeds", "mean_base_s", "mean_auto_s")  # fmt: skip
        out.append(
            {**{k: g[k] for k in keep}, "mean_diff_s": iv.mean, "t_low_s": iv.t_low,
             "t_high_s": iv.t_high, "boot_low_s": iv.boot_low, "boot_high_s": iv.boot_high}
        )  # fmt: skip
    return pa.Table.from_pylist(out, schema=AUTO_SCHEMA)


def mechanism_tables(con: duckdb.DuckDBPyConnection) -> dict[str, pa.Table]:
    """The mechanism tables of the study the catalog is restricted to, and the "why"
    paragraph (one sentence per row)."""
    out = {
        "segment_delays": run_metric(con, "segment_delays"),
        "approach_service": run_metric(con, "approach_service"),
        "platoon_participation": run_metric(con, "platoon_participation"),
        "saturation_pairs": run_metric(con, "saturation_pairs"),
        "auto_links": auto_links(con),
    }
    sentences = why_sentences(out)
    out["why"] = pa.table({"sentence": pa.array(sentences, pa.string())})
    return out


# ---------------------------------------------------------------- the paragraph


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


def _s(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f} s"


def _rows(table: pa.Table, **match: Any) -> list[dict[str, Any]]:
    return [r for r in table.to_pylist() if all(r.get(k) == v for k, v in match.items())]


def _one(table: pa.Table, **match: Any) -> dict[str, Any] | None:
    """The one row matching; ``arm`` may be ``cacc_auto``: CACC with an explicit edge list
    beside CACC with the keyword ``base`` links (both are arm cacc_base in run_arms.sql), and
    ``cacc_base`` then means the keyword's rows (the explicit list's when there is none)."""
    arm = match.pop("arm", None)
    if arm not in ("cacc_base", "cacc_auto"):
        rows = _rows(table, **match, **({} if arm is None else {"arm": arm}))
        return rows[0] if len(rows) == 1 else None
    rows = _rows(table, arm="cacc_base", **match)
    keyword = [r for r in rows if r.get("platoon_links") == "base"]
    listed = [r for r in rows if str(r.get("platoon_links") or "").startswith("[")]
    chosen = (keyword or listed or rows) if arm == "cacc_base" else (listed if keyword else [])
    return chosen[0] if len(chosen) == 1 else None


def _comparison_share(tables: dict[str, pa.Table], context: str) -> int | None:
    shares = sorted({r["share_pct"] for r in _rows(tables["segment_delays"], context_id=context)
                     if r["arm"] != "none"})  # fmt: skip
    if not shares:
        return None
    return COMPARISON_SHARE_PCT if COMPARISON_SHARE_PCT in shares else shares[-1]


def why_sentences(tables: dict[str, pa.Table]) -> list[str]:
    """The "why" paragraph of an arterial study from its mechanism tables (see the module
    docstring); empty when the study logged no edge exits."""
    segments = tables["segment_delays"]
    contexts = sorted({r["context_id"] for r in segments.to_pylist()})
    out: list[str] = []
    for context in contexts:
        if len(contexts) > 1:
            out.append(f"Configuration {context}:")
        out += _context_sentences(tables, context)
    return out


def _bottleneck(segments: pa.Table, context: str, route: str, share: int | None):
    """(arm, share, row) of the route's segment with the largest delay share: at 0 %, else
    with ACC at the comparison share."""
    for arm, pct in (("none", 0), ("acc", share)):
        rows = _rows(segments, context_id=context, route=route, vtype="all", arm=arm,
                     share_pct=pct)  # fmt: skip
        rows = [r for r in rows if r["segment"] != "none" and r["delay_share"] is not None]
        if rows:
            return arm, pct, max(rows, key=lambda r: (r["delay_share"], r["segment"]))
    return None


def _context_sentences(tables: dict[str, pa.Table], context: str) -> list[str]:
    segments = tables["segment_delays"]
    share = _comparison_share(tables, context)
    out: list[str] = []
    links_row = (
        _one(tables["platoon_participation"], context_id=context, arm="cacc_base",
             share_pct=share) if share is not None else None
    )  # fmt: skip
    link_edges = set(((links_row or {}).get("link_edges") or "").split(",")) - {""}
    described: set[str] = set()  # approaches already described (routes A and B share some)
    for route in ("A", "B"):
        found = _bottleneck(segments, context, route, share)
        if found is None:
            continue
        arm, pct, top = found
        where = "at 0 %" if arm == "none" else f"with ACC at {pct} %"
        sentence = (
            f"Route {route}: {where}, the segment ending at signal {top['segment']} (edges "
            f"{top['edges']}) holds {_pct(top['delay_share'])} of the route's delay, "
            f"{_s(top['delay_per_veh_s'])} per vehicle of {_s(top['time_per_veh_s'])} spent "
            f"there (n = {top['n_veh']} vehicles, {top['n_runs']} runs)"
        )
        if share is not None:
            cells = []
            for a, label in (("acc", "ACC"), ("cacc_base", "CACC with the base links")):
                r = _one(segments, context_id=context, route=route, vtype="all", arm=a,
                         share_pct=share, segment=top["segment"])  # fmt: skip
                if r is not None:
                    cells.append(f"{_s(r['delay_per_veh_s'])} with {label} (n = {r['n_veh']})")
            if cells:
                sentence += f"; at {share} % its delay is " + " and ".join(cells)
        out.append(sentence + ".")
        approach = top["approach"]
        if approach in described:
            continue
        described.add(approach)
        if link_edges and approach:
            on_links = approach in link_edges
            out.append(
                f"Its approach {approach} is {'' if on_links else 'not '}one of the platoon "
                f"links ({', '.join(sorted(link_edges))})."
            )
        out += _service_sentence(tables, context, top["segment"], approach, share)
    auto_row = (
        _one(tables["platoon_participation"], context_id=context, arm="cacc_auto",
             share_pct=share) if share is not None else None
    )  # fmt: skip
    for r, auto in ((links_row, False), (auto_row, True)):
        if r is None:
            continue
        label = f"the finder's links {r['link_edges']}" if auto else "base links"
        out.append(
            f"At {share} % CACC ({label}), {r['n_joined']} of the {r['n_cacc_on_links']} "
            f"CACC vehicles on the platoon links joined a platoon ({_pct(r['join_share'])}, "
            f"n = {r['n_runs']} runs); {r['n_platoons']} platoons of "
            f"{r['mean_platoon_size_veh']} vehicles on average (at most "
            f"{r['max_platoon_size_veh']}), and a vehicle that joined spent "
            f"{_s(r['follower_time_per_joined_s'])} as a follower."
        )
    out += _headway_sentence(tables, context, share)
    out += _auto_sentence(tables, context)
    return out


def _service_sentence(
    tables: dict[str, pa.Table], context: str, tls: str, approach: str | None, share: int | None
) -> list[str]:
    if approach is None:
        return []
    cells = []
    for arm, pct, label in (("none", 0, "0 %"), ("acc", share, f"ACC {share} %"),
                            ("cacc_base", share, f"CACC {share} %")):  # fmt: skip
        r = _one(tables["approach_service"], context_id=context, arm=arm, share_pct=pct,
                 tls=tls, approach=approach)  # fmt: skip
        if r is not None:
            cells.append(
                f"{r['served_per_green_veh']} vehicles per green and {_pct(r['clear_share'])} "
                f"of greens cleared at {label} (n = {r['n_greens']} greens)"
            )
    if not cells:
        return []
    return [f"The approach {approach} of {tls} served " + "; ".join(cells) + "."]


def _headway_sentence(tables: dict[str, pa.Table], context: str, share: int | None) -> list[str]:
    if share is None:
        return []
    pairs = tables["saturation_pairs"]
    cells = []
    for leader, follower in (("cacc", "cacc"), ("ordinary", "cacc"), ("ordinary", "ordinary")):
        r = _one(pairs, context_id=context, arm="cacc_base", share_pct=share,
                 leader_vtype=leader, vtype=follower)  # fmt: skip
        if r is not None:
            cells.append(
                f"{follower} behind {leader} {r['saturation_headway_s']:.2f} s "
                f"(n = {r['n_headways']})"
            )
    if not cells:
        return []
    return [f"Saturation headways at the stop bars at {share} % CACC: " + ", ".join(cells) + "."]


def _auto_sentence(tables: dict[str, pa.Table], context: str) -> list[str]:
    out = []
    for r in _rows(tables["auto_links"], context_id=context, vtype="all"):
        interval = (
            f" [{r['t_low_s']:.1f}, {r['t_high_s']:.1f}] s" if r["t_low_s"] is not None else ""
        )
        out.append(
            f"The bottleneck finder's links ({r['auto_edges']}) minus the base links at "
            f"{r['share_pct']} % CACC, route {r['route']}: {r['mean_diff_s']:+.1f} s"
            f"{interval} (paired t 95 %, n = {r['n_seeds']} seeds)."
        )
    return out
