"""``acclab reproduce NAME``: run the study (``pipeline.studies.reproduce``), then print it.

The studies themselves are declared in ``pipeline.studies``; this module checks the flags,
draws the progress bar and prints what the study returned. The printers only print: one per
study, each reading the tables it is given. An empty table is shown as empty, with the
line that says why.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow as pa
from rich.console import Console
from rich.markup import escape

from pipeline import studies
from pipeline.analysis import paper
from pipeline.analysis import tables as study_tables
from pipeline.analysis.paired import VERDICT_BRIEF_COLUMNS
from pipeline.commands.common import writable_store
from pipeline.commands.simulate import sweep_bar, sweep_progress
from pipeline.errors import AcclabError
from pipeline.outputs.present import check_format, render, render_tables
from pipeline.studies.base import run_study

Printer = Callable[[Any, str, Console], None]


def reproduce(
    data_dir: Path,
    name: str,
    fmt: str,
    out: Console,
    err: Console,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    **params: Any,
) -> None:
    """``acclab reproduce NAME``: every check before any work, the study, its printer."""
    check_format(fmt)
    definition = studies.definition(name)
    parsed = definition.parse(params)  # a bad parameter: one line, nothing run
    if workers is not None and workers < 1:
        raise AcclabError("--workers must be at least 1")
    writable_store(data_dir)
    with sweep_bar(err) as bar:
        task = bar.add_task(definition.name, total=None, label="")
        run = run_study(
            data_dir, definition, parsed, workers=workers, scheduler=scheduler,
            progress=sweep_progress(bar, task),
        )  # fmt: skip
    PRINTERS[definition.name](run.tables, fmt, out)
    readers = definition.figures or definition.report_sections
    if fmt == "table" and readers and run.study_id != definition.name:
        out.print(
            f"study {run.study_id}: plot and report read it with "
            f"--study {definition.name}={run.study_id}", markup=False, highlight=False,
        )  # fmt: skip


def print_table3(table: pa.Table, fmt: str, out: Console) -> None:
    render(
        table, fmt, title="Table 3: vehicles through the first signal in 60 s", console=out,
        limit=None,
    )  # fmt: skip
    if fmt == "table":
        out.print(study_tables.table3_note(table), highlight=False)


def print_penetration(table: pa.Table, fmt: str, out: Console) -> None:
    """One rich table per (experiment, kind): median [q1-q3] per model beside f(lambda)."""
    if fmt != "table":
        render(table, fmt, console=out)
        return
    from rich.table import Table

    rows = table.to_pylist()
    groups: dict[tuple[str, str], dict[float, dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["experiment"], r["kind"]), {}).setdefault(r["share"], {})[
            r["model"]
        ] = r
    for (experiment, kind), by_share in groups.items():
        t = Table(
            title=escape(
                f"{experiment.replace('_', ' ')}, {kind.upper()}: vehicles through the first "
                "signal in 60 s, median [q1-q3] over orderings"
            ),
            header_style="bold",
        )
        t.add_column("share", justify="right")
        for model in paper.MODELS:
            t.add_column(model, justify="right")
        t.add_column("orderings", justify="right")
        t.add_column("equilibrium 60/theta", justify="right")
        if experiment == "red_light":
            t.add_column("link cap", justify="right")
        for share in sorted(by_share):
            cells = by_share[share]
            any_row = next(iter(cells.values()))
            line = [f"{share:.0%}"]
            for model in paper.MODELS:
                c = cells.get(model)
                line.append(escape(f"{c['median']:g} [{c['q1']:g}-{c['q3']:g}]") if c else "-")
            line.append(str(any_row["orderings"]))
            line.append(f"{any_row['equilibrium_vpm']:.1f}")
            if experiment == "red_light":
                line.append(f"{any_row['link_capacity_vpm']:.1f}")
            t.add_row(*line)
        out.print(t)
    seeds = sorted({s for r in rows for s in (r["seeds"] or "").split(",") if s})
    out.print(
        f"seed(s) {', '.join(seeds)}; orderings drawn independently with probability = share "
        "(the authors' method). The equilibrium curve is an upper bound: it gives every CACC "
        "vehicle CACC parameters (pipeline/errata.md)."
    )


def print_ordering(table: pa.Table, fmt: str, out: Console) -> None:
    render(
        table, fmt,
        title="Ordering: vehicles through the first signal in 60 s by placement of equipped "
        "vehicles (random: median of orderings)",
        console=out, limit=None,
    )  # fmt: skip
    if fmt == "table":
        rows = table.to_pylist()
        beats = [r["head25_beats_tail50"] for r in rows]
        cacc_gain = [r["interleave_gain_over_acc"] for r in rows if r["kind"] == "cacc"]
        out.print(
            f"25 % at the head beats 50 % at the tail in {sum(beats)} of {len(beats)} rows; "
            f"interleaved CACC gains {max(cacc_gain, default=0):g} vehicles at most over "
            "interleaved ACC (a CACC vehicle behind an ordinary one drives as ACC)."
        )


def print_macro(table: pa.Table, fmt: str, out: Console) -> None:
    render(
        table, fmt,
        title="Red light: vehicles through the first signal in 60 s, micro vs macro",
        console=out, limit=None,
    )  # fmt: skip
    if fmt == "table":
        out.print(
            "macro_default: supply-limited flux, gap averaged with the next link's (the "
            "authors' code), upwind convection as printed; macro_paper_literal: the equations "
            "as printed (IIDM never leaves the jam). See docs/macro.md."
        )


ARTERIAL_TITLES = {
    "table6_travel_times": "Table 6: mean travel time (s) by route, class, ACC/CACC and "
    "share; *_delay_s: the wait to enter the network",
    "table7_platoon_links": "Table 7: CACC, platooning on the base (P) vs extra (P) links",
    "table6_beside_paper": "Table 6 beside the paper's (paper_*: the authors' North Bethesda "
    "numbers, rescaled by their script; n_runs: runs per cell)",
    "table7_beside_paper": "Table 7 beside the paper's (paper_*; n_runs: runs per cell)",
    "route_travel_times": "Table 6 on any scenario: mean travel time (s) per route group "
    "(labelled routes, O-D or all vehicles), class (equipped class, vClass, vType), "
    "ACC/CACC and share",
    "route_platoon_links": "Table 7 on any scenario: CACC, base vs extra links, per route "
    "group and class",
    "spread": "Seed-to-seed spread of the run means (all vehicles)",
    "bottleneck": "Bottleneck test: approaches whose queue is not served in every cycle",
    "signal_performance": "Split failures per hour and arrivals on green (ATSPM) at every "
    "signal and phase, by arm and share",
    "paired": "Paired same-seed differences b - a (s), 95 % intervals: paired t and bootstrap",
    "verdicts": "Verdicts on the paper's travel-time claims (each piece of evidence) with "
    "power: mdd_s detectable at n (80 %, paired t), the paper's difference, the seeds it "
    "needs, TOST p at ± the paper's difference",
    "verdict_summary": "Verdicts on the paper's travel-time claims",
    "segment_delays": "Where the time goes: time and delay per vehicle by signal-to-signal "
    "segment, route, class and arm (delay: above the run's fastest traversal of each edge)",
    "approach_service": "Vehicles served per green (green + yellow) and share of greens whose "
    "queue clears, per signalized approach and arm",
    "platoon_participation": "Platoons on the platoon links: CACC vehicles that join, sizes, "
    "time as a follower",
    "saturation_pairs": "Saturation headway at the stop bars by leader pair (positions >= 5)",
    "auto_links": "The bottleneck finder's links minus the base links, same seed (95 % intervals)",
    "why": "Why",
}
# on screen the delays of all vehicles only and the approaches of routes A and B (every row
# with --format csv/json)
MECHANISM_ALL_ONLY = ("segment_delays",)


def print_arterial(tables: dict[str, pa.Table], fmt: str, out: Console) -> None:
    """Every table of the study; on screen the paired table's key rows and the verdicts'
    main columns (all of them with --format csv/json) and, for a table without rows, the
    line that says why."""
    from pipeline.studies.arterial import EMPTY_REASONS

    if fmt != "table":
        render_tables(tables, fmt, console=out, titles=ARTERIAL_TITLES, limit=None)
        return
    shown = dict(tables)
    paired = shown["paired"]
    if paired.num_rows and {"class", "comparison"} <= set(paired.column_names):
        keep = [
            i for i, r in enumerate(paired.select(["class", "comparison"]).to_pylist())
            if r["class"] == "all" and r["comparison"] in ("cacc_vs_acc", "extra_vs_base")
        ]  # fmt: skip
        shown["paired"] = paired.take(pa.array(keep, pa.int64()))
    verdicts = shown.get("verdicts")
    if verdicts is not None and set(VERDICT_BRIEF_COLUMNS) <= set(verdicts.column_names):
        shown["verdicts"] = verdicts.select(list(VERDICT_BRIEF_COLUMNS))  # the rest: csv/json
    for name in MECHANISM_ALL_ONLY:
        table = shown.get(name)
        if table is not None and table.num_rows and "vtype" in table.column_names:
            keep = [i for i, v in enumerate(table.column("vtype").to_pylist()) if v == "all"]
            shown[name] = table.take(pa.array(keep, pa.int64()))
    service, segments = shown.get("approach_service"), shown.get("segment_delays")
    if service is not None and segments is not None and segments.num_rows:
        on_routes = set(segments.column("approach").to_pylist())  # approaches of routes A, B
        keep = [i for i, a in enumerate(service.column("approach").to_pylist()) if a in on_routes]
        shown["approach_service"] = service.take(pa.array(keep, pa.int64()))
    why = shown.pop("why", None)
    for name, table in shown.items():
        title = ARTERIAL_TITLES.get(name, name)
        if table.num_rows == 0:
            reason = EMPTY_REASONS.get(name, "no rows in this study")
            out.print(f"{title}: empty ({reason})", highlight=False, markup=False)
            continue
        render(table, fmt, title=title, console=out, limit=None)
    if why is not None:
        sentences = why.column("sentence").to_pylist() if why.num_rows else []
        text = " ".join(sentences) if sentences else f"empty ({EMPTY_REASONS['why']})"
        out.print(f"{ARTERIAL_TITLES['why']}: {text}", highlight=False, markup=False)
    out.print(
        "Raw SUMO numbers: the paper's published table was linearly rescaled "
        "(pipeline/errata.md); expect its trends, not its values. See docs/sumo.md."
    )


PRINTERS: dict[str, Printer] = {
    "table3": print_table3,
    "penetration": print_penetration,
    "ordering": print_ordering,
    "macro": print_macro,
    "arterial": print_arterial,
}
