"""One self-contained HTML report of the whole reproduction (``acclab report --out f.html``).

Reads the catalog only, one study per section (``pipeline.store.studies``): every table of the
paper with the paper's numbers beside ours, each computed from exactly the batches of the
study it names (Table 3 and Tables 1-2 from ``table3``, Table 4 and the macro comparison
from ``macro``, Table 5, the throughput-share and equilibrium tables from ``penetration``,
Tables 6-7 from ``arterial``); every figure of :mod:`pipeline.outputs.figures` embedded as a base64
PNG; the conventions recorded in the run configs; the errata (``pipeline/errata.md``); the
studies and runs it came from. A section whose study is missing, incomplete or stale shows
the command that produces it in its place. Every sentence that states a result is computed
from the table it describes.

Choices:
- Our Table 3 cell is the throughput at detector ``x0`` of the one run of that cell in the
  ``table3`` study.
- Travel times come from ``travel_times.sql`` over the ``arterial`` study (the paper's
  Table 6 layout; its class ``equipped`` is the paper's ``[C]ACC``), means over the study's
  seeds (n in the table). Table 7's "additional platooning" columns rerun it with the
  DuckDB variable ``platoon_links = 'extra'``.
- The paper's travel times were rescaled by the authors' script (``pipeline/errata.md``):
  ours are raw SUMO values and are not expected to match.
"""

from __future__ import annotations

import base64
import datetime as dt
import html
import re
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import duckdb
import pyarrow as pa

from pipeline.analysis import paper as published
from pipeline.analysis import tables
from pipeline.errors import AcclabError
from pipeline.outputs import figures
from pipeline.outputs.files import write_text
from pipeline.sql.loader import metric_names, metric_sql, run_query, run_sql
from pipeline.store.store import code_version

NOT_RUN = "not run"
# config keys that record a convention the paper leaves open (DESIGN.md)
CONVENTION_KEYS = (
    "iidm_free_exponent",
    "head_leader_gap_m",
    "no_creep",
    "cah_enabled",
    "cacc_coolness",
    "cah_leader_accel",
    "detectors_m",
    "count_window_start_s",
    "count_window_s",
    "detector_convention",
    "gap_average",
    "upwind",
    "iidm_too_close_exponent",
    "rho_clip",
    "supply_wave_speed_mps",
)
ERRATA = "errata.md"  # in this package: the paper's errata in the project's words


@dataclass
class ReportTable:
    """One table of the report: a title, column names, rows of cells (str/number/None)."""

    key: str
    title: str
    columns: list[str]
    rows: list[list[Any]] = field(default_factory=list)
    note: str = ""
    not_run: str | None = None  # set when the table has no data at all


@dataclass
class ReportFigure:
    name: str
    paper_label: str
    caption: str
    png: bytes | None
    not_run: str | None = None


@dataclass
class Report:
    generated_at: str
    code_version: str
    tables: list[ReportTable]
    figures: list[ReportFigure]
    runs: ReportTable
    conventions: ReportTable
    notes_markdown: str
    figures_drawn: bool = True  # False: built without figures (``acclab report --no-figures``)


def _rows(con: duckdb.DuckDBPyConnection, sql: str, params: Sequence[Any] = ()) -> list[dict]:
    return run_sql(con, sql, params=list(params) or None).to_pylist()


def _fmt(value: Any) -> str:
    if value is None:
        return NOT_RUN
    if isinstance(value, float):
        return f"{value:.0f}" if value.is_integer() else f"{value:.4g}"
    if isinstance(value, list):
        return ", ".join(_fmt(v) for v in value)
    return str(value)


# --- tables ----------------------------------------------------------------------------------


def table3(con: duckdb.DuckDBPyConnection) -> ReportTable:
    """Paper Table 3 (veh/min through the first signal in 60 s) with ours: the ``table3``
    study's table (``pipeline.analysis.tables.table3``), its note computed from it."""
    computed = tables.table3(con)
    rows = computed.to_pylist()
    ours = {(r["a_max"], r["experiment"], r["model"]): r for r in rows}
    out = ReportTable(
        "table3",
        "Table 3 — intersection throughput (vehicles per minute), paper vs ours",
        ["a_max (m/s²)", "experiment"]
        + [f"{m} {w}" for m in published.MODELS for w in ("paper", "ours")]
        + ["matches"],
        note="Ours: throughput.sql at detector x0, crossings with 0 <= t < 60 s, one run per "
        f"cell (n = {len(rows)} runs). " + tables.table3_note(computed),
    )
    for (a_max, exp), paper in published.TABLE3_ROWS.items():
        cells: list[Any] = [a_max, exp]
        matches = 0
        for model, p in zip(published.MODELS, paper, strict=True):
            cell = ours.get((a_max, exp, model))
            value = None if cell is None else cell["ours"]
            matches += int(value == p)
            cells += [p, value]
        cells.append(f"{matches}/3")
        out.rows.append(cells)
    return out


def _config_values(
    con: duckdb.DuckDBPyConnection, simulator: str, json_path: str
) -> list[Any] | None:
    rows = run_query(
        con, "config_values", variables={"simulator": simulator, "json_path": json_path}
    ).to_pylist()
    if not rows:
        return None
    values = []
    for r in rows:
        text = str(r["v"]).strip('"')
        try:
            values.append(float(text))
        except ValueError:
            values.append(text)
    return values


def parameter_table(
    con: duckdb.DuckDBPyConnection,
    key: str,
    title: str,
    simulator: str,
    spec: Sequence[tuple[str, float, str]],
) -> ReportTable:
    """A parameter table: the paper's value beside every value our stored runs used."""
    out = ReportTable(key, title, ["parameter", "paper", "ours (stored runs)", "config key"])
    any_value = False
    for label, paper, path in spec:
        values = _config_values(con, simulator, path)
        any_value |= values is not None
        out.rows.append([label, paper, values, path.removeprefix("$.")])
    if not any_value:
        out.not_run = f"no {simulator} runs in the catalog"
    return out


def macro_jam_density(con: duckdb.DuckDBPyConnection) -> list[Any] | None:
    rows = run_query(con, "macro_jam_density").to_pylist()
    return [r["rho_j"] for r in rows if r["rho_j"] is not None] or None


PAPER_CLASS = {"ordinary": "ordinary", "equipped": "[C]ACC", "all": "all"}


def _travel_cells(
    con: duckdb.DuckDBPyConnection | str, platoon_links: str | None = None
) -> dict[tuple[int, str], dict[str, Any]] | str:
    """{(share %, paper class): travel_times.sql row}, or why not (a string). The study must
    hold one configuration (scenario, model, context): two would be two tables."""
    if isinstance(con, str):
        return con
    try:
        rows = figures.travel_times_table(con, platoon_links).to_pylist()
    except AcclabError as exc:
        return str(exc)
    if not rows:
        return "no SUMO runs with travel times"
    configs = {(r.get("scenario"), r.get("model"), r.get("context_id")) for r in rows}
    if len(configs) > 1:
        return f"the selection holds {len(configs)} configurations (scenario, model, context)"
    return {
        (round(float(r["share_pct"])), PAPER_CLASS.get(r["class"], r["class"])): r for r in rows
    }


def travel_time_tables(con: duckdb.DuckDBPyConnection | str) -> list[ReportTable]:
    """Paper Tables 6 and 7 (mean travel time, s) with ours from travel_times.sql (``con``
    a string: why ours are missing; the paper's columns are still shown).

    Table 7's "additional" columns rerun travel_times.sql with ``platoon_links = 'extra'``.
    """
    base = _travel_cells(con)
    extra = _travel_cells(con, "extra")

    def get(cells: dict | str, pct: int, vclass: str, column: str) -> Any:
        if isinstance(cells, str) or (pct, vclass) not in cells:
            return None
        return cells[(pct, vclass)].get(column)

    t6 = ReportTable(
        "table6",
        "Table 6 — mean travel time (s) by [C]ACC share, class and route, paper vs ours",
        ["[C]ACC %", "class"]
        + [f"{r} {k} {w}" for r in ("A", "B") for k in ("ACC", "CACC") for w in ("paper", "ours")],
        note="The paper's numbers were rescaled by the authors' script (pipeline/errata.md); "
        "ours are raw SUMO travel times (travel_times.sql: arrive minus depart, mean over seeds).",
    )
    for (pct, vclass), paper in published.TABLE6.items():
        cells: list[Any] = [pct, vclass]
        for column, p in zip(("a_acc_s", "a_cacc_s", "b_acc_s", "b_cacc_s"), paper, strict=True):
            cells += [p, get(base, pct, vclass, column)]
        t6.rows.append(cells)
    t7 = ReportTable(
        "table7",
        "Table 7 — CACC travel time (s): original vs additional platooning links",
        ["CACC %", "class"]
        + [
            f"{r} {v} {w}"
            for r in ("A", "B")
            for v in ("original", "additional")
            for w in ("paper", "ours")
        ],
        note="Original: platoon_links = 'base' (the paper's P links); additional: 'extra'.",
    )
    for (pct, vclass), paper in published.TABLE7.items():
        cells = [pct, vclass]
        for (cells_src, column), p in zip(
            ((base, "a_cacc_s"), (extra, "a_cacc_s"), (base, "b_cacc_s"), (extra, "b_cacc_s")),
            paper,
            strict=True,
        ):
            cells += [p, get(cells_src, pct, vclass, column)]
        t7.rows.append(cells)
    if isinstance(base, str):
        t6.not_run = t7.not_run = base
    elif isinstance(extra, str) or not any(
        get(extra, pct, c, "a_cacc_s") is not None for pct, c in published.TABLE7
    ):
        t7.note += " No runs with the extra platoon links yet."
    return [t6, t7]


def share_table(con: duckdb.DuckDBPyConnection) -> ReportTable:
    """Median throughput over orderings against share (the data of fig. acc-cacc-per-model)."""
    out = ReportTable(
        "throughput_share",
        "Throughput against ACC/CACC share (median veh/min over orderings) and the equilibrium",
        [
            "experiment",
            "kind",
            "share %",
            "gipps",
            "iidm",
            "helly",
            "orderings",
            "equilibrium (veh/min)",
        ],
        note="Equilibrium: equilibrium.sql, f = 60/θ(λ), capped for red light by "
        "kΔ/(λg' + (1-λ)g_min + l), Δ = 300 m, k = 1.",
    )
    try:
        data = figures.throughput_by_share(con).to_pylist()
    except AcclabError as exc:
        out.not_run = str(exc)
        return out
    eq = {
        (r["experiment"], r["kind"], round(r["share"], 6)): r["veh_per_min"]
        for r in figures.equilibrium_curve(con).to_pylist()
    }
    cells: dict[tuple[str, str, float], dict[str, Any]] = {}
    for r in data:
        key = (r["experiment"], r["kind"], round(r["share"], 6))
        cells.setdefault(key, {"orderings": 0})[r["model"]] = r["median_veh_per_min"]
        cells[key]["orderings"] = max(cells[key]["orderings"], r["orderings"])
    for key in sorted(cells):
        c = cells[key]
        out.rows.append(
            [
                key[0],
                key[1],
                round(key[2] * 100, 4),
                c.get("gipps"),
                c.get("iidm"),
                c.get("helly"),
                c["orderings"],
                eq.get(key),
            ]
        )
    if not out.rows:
        out.not_run = "no micro runs: run `acclab reproduce penetration`"
    return out


def equilibrium_table(con: duckdb.DuckDBPyConnection) -> ReportTable:
    """The equilibrium flows quoted in section 4 (1440, 2400, 3000 veh/h)."""
    out = ReportTable(
        "equilibrium",
        "Equilibrium flows (section 4), paper vs equilibrium.sql",
        ["case", "paper (veh/h)", "ours (veh/h)"],
    )
    eq = {
        (r["kind"], round(r["share"], 6)): r["veh_per_h"]
        for r in figures.equilibrium_curve(con).to_pylist()
        if r["experiment"] == "free_road"
    }
    for label, paper, key in (
        ("0 % ACC/CACC", 1440, ("acc", 0.0)),
        ("100 % ACC", 2400, ("acc", 1.0)),
        ("100 % CACC", 3000, ("cacc", 1.0)),
    ):
        out.rows.append([label, paper, eq.get(key)])
    return out


def runs_table(con: duckdb.DuckDBPyConnection) -> ReportTable:
    rows = run_query(con, "runs_overview").to_pylist()
    out = ReportTable(
        "runs",
        "Runs in the catalog",
        [
            "simulator",
            "experiment",
            "model",
            "runs",
            "batches",
            "code versions",
            "first created",
            "last created",
        ],
        rows=[list(r.values()) for r in rows],
    )
    if not rows:
        out.not_run = "the catalog is empty"
    return out


def conventions_table(con: duckdb.DuckDBPyConnection) -> ReportTable:
    out = ReportTable(
        "conventions",
        "Conventions recorded in the run configs (where the paper is ambiguous)",
        ["simulator", "config key", "values used"],
    )
    for sim in ("micro", "macro", "sumo"):
        for key in CONVENTION_KEYS:
            values = _config_values(con, sim, f"$.{key}")
            if values is not None:
                out.rows.append([sim, key, values])
    for name in ("throughput", "headways"):
        if name in metric_names():
            first = metric_sql(name).splitlines()[0].removeprefix("--").strip()
            out.rows.append(["sql", f"{name}.sql", first])
    return out


# --- figures, notes, assembly ------------------------------------------------------------------


def report_figures(
    data_dir: Path,
    where: str | None = None,
    studies: dict[str, str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[ReportFigure]:
    """Every figure drawn from its study; a figure whose study is missing shows why and
    the command that produces it."""
    with tempfile.TemporaryDirectory(prefix="acclab-report-") as tmp:
        result = figures.plot(
            data_dir, "all", Path(tmp), where=where, studies=studies, progress=progress
        )
        drawn = {path.stem: path.read_bytes() for path in result.paths}
        skipped = dict(result.skipped)
    out = []
    for spec in figures.FIGURES.values():
        png = next((b for stem, b in drawn.items() if _figure_file(spec.name) == stem), None)
        out.append(
            ReportFigure(spec.name, spec.paper_label, spec.caption, png, skipped.get(spec.name))
        )
    return out


def _figure_file(name: str) -> str:
    """The PNG stem a figure writes (figures._save names)."""
    return {
        "trajectories-free": "trajectories_free_road",
        "trajectories-red": "trajectories_red_light",
        "detector-free": "detector_free_road",
        "detector-red": "detector_red_light",
        "amax": "amax_comparison",
        "acc-portion-free": "acc_portion_free_road",
        "acc-portion-red": "acc_portion_red_light",
        "throughput-share": "throughput_share",
        "macro-contours": "macro_contours",
        "queues": "queues",
        "travel-times": "travel_times",
        "paired-differences": "paired_differences",
        "signal-performance": "signal_performance",
    }[name]


def read_errata() -> str:
    """The errata and conventions shipped in this package (``pipeline/errata.md``)."""
    from importlib import resources

    return (resources.files("pipeline") / ERRATA).read_text(encoding="utf-8")


Opener = Callable[..., duckdb.DuckDBPyConnection]


def build_report(
    data_dir: Path,
    *,
    where: str | None = None,
    studies: dict[str, str] | None = None,
    figure_source: Callable[..., list[ReportFigure]] | None = report_figures,
    catalog: Opener | None = None,
    progress: Callable[[str], None] | None = None,
) -> Report:
    """Everything the report shows, as data, each section from its study (``studies`` maps
    a study name to a variant's id, as in :func:`pipeline.outputs.figures.plot`)."""
    from pipeline.sql.catalog import open_catalog

    opener = catalog or open_catalog
    cons: dict[str | None, duckdb.DuckDBPyConnection | str] = {}

    def study(name: str | None) -> duckdb.DuckDBPyConnection | str:
        name = (studies or {}).get(name, name) if name else None
        if name not in cons:
            try:
                cons[name] = opener(data_dir, study=name, where=where)
            except AcclabError as exc:
                cons[name] = str(exc)
        return cons[name]

    def section(name: str, build: Callable[[duckdb.DuckDBPyConnection], Any], key: str,
                title: str) -> list[ReportTable]:  # fmt: skip
        con = study(name)
        if isinstance(con, str) and build is not travel_time_tables:
            return [ReportTable(key, title, [], not_run=con)]
        built = build(con)
        return built if isinstance(built, list) else [built]

    tables_out = [
        *section("table3", lambda c: parameter_table(
            c, "table1", "Table 1 — car-following defaults", "micro", published.TABLE1),
            "table1", "Table 1 — car-following defaults"),
        *section("table3", lambda c: parameter_table(
            c, "table2", "Table 2 — IIDM and Helly parameters", "micro", published.TABLE2),
            "table2", "Table 2 — IIDM and Helly parameters"),
        *section("table3", table3, "table3", "Table 3 — intersection throughput"),
        *section("macro", _table4, "table4", "Table 4 — macro-model defaults"),
        *section("penetration", lambda c: parameter_table(
            c, "table5", "Table 5 — τ and g_min per vehicle type", "micro", published.TABLE5),
            "table5", "Table 5 — τ and g_min per vehicle type"),
        *section("arterial", travel_time_tables, "table6", "Tables 6 and 7 — travel times"),
        *section("arterial", lambda c: verdict_tables(c, "arterial"), "verdicts",
                 "Verdicts on the paper's travel-time claims"),
        *[t for sid in _other_arterial_studies(data_dir, studies)
          for t in section(sid, lambda c, sid=sid: verdict_tables(c, sid), f"verdicts-{sid}",
                           f"Verdicts, study {sid}")],
        *section("arterial", lambda c: mechanism_report(c, "arterial"), "mechanism",
                 "Why: where the time goes, service per green, platoons, headways"),
        *[t for sid in _other_arterial_studies(data_dir, studies)
          for t in section(sid, lambda c, sid=sid: mechanism_report(c, sid), f"mechanism-{sid}",
                           f"Why, study {sid}")],
        *section("penetration", share_table, "throughput_share", "Throughput against share"),
        *section("penetration", equilibrium_table, "equilibrium", "Equilibrium flows"),
    ]  # fmt: skip
    everything = study(None)
    return Report(
        generated_at=dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
        code_version=code_version(),
        tables=tables_out,
        figures=figure_source(data_dir, where, studies, progress) if figure_source else [],
        runs=runs_table(everything) if not isinstance(everything, str) else
        ReportTable("runs", "Studies and runs", [], not_run=everything),
        conventions=conventions_table(everything) if not isinstance(everything, str) else
        ReportTable("conventions", "Conventions", [], not_run=everything),
        notes_markdown=read_errata(),
        figures_drawn=figure_source is not None,
    )  # fmt: skip


def _other_arterial_studies(data_dir: Path, chosen: dict[str, str] | None) -> list[str]:
    """Every arterial study in the store besides the one the report's arterial section
    reads (external scenarios, variants): each gets its own verdict section."""
    from pipeline.store import studies as study_records

    main = (chosen or {}).get("arterial", "arterial")
    try:
        records = study_records.all_studies(data_dir)
    except OSError:
        return []
    return sorted(
        r.study_id for r in records
        if r.name.startswith("arterial") and r.study_id != main
    )  # fmt: skip


def verdict_tables(con: duckdb.DuckDBPyConnection, study_id: str) -> list[ReportTable]:
    """The verdicts of one arterial study (summary and every piece of evidence), computed
    from its paired same-seed differences (pipeline.paired)."""
    from pipeline.analysis import paired

    evidence = paired.verdicts(con)
    summary = paired.verdict_summary(evidence)
    n = min(summary.column("n_seeds").to_pylist(), default=0)
    key = study_id.replace("_", "-")
    out = [
        ReportTable(
            f"verdicts-{key}",
            f"Verdicts on the paper's travel-time claims — study {study_id} (n = {n} seeds)",
            summary.column_names,
            rows=[list(r.values()) for r in summary.to_pylist()],
            note="supports: both 95 % intervals (paired t, bootstrap) on the claimed side; "
            "contradicts: both on the other side; cannot tell: otherwise. "
            + _verdict_sentence(summary),
        ),
        ReportTable(
            f"evidence-{key}",
            f"The evidence behind each verdict — study {study_id}",
            ["claim", "route", "evidence", "n", "mean (s)", "t 95 %", "bootstrap 95 %",
             "verdict", "detectable (s)", "paper (s)", "seeds needed", "TOST p", "reason"],
            rows=[
                [r["claim"], r["route"], r["evidence"], r["n_seeds"], r["mean_diff_s"],
                 _interval(r["t_low_s"], r["t_high_s"]),
                 _interval(r["boot_low_s"], r["boot_high_s"]), r["verdict"], r["mdd_s"],
                 r["paper_diff_s"], r["seeds_needed"], r["tost_p"], r["reason"]]
                for r in evidence.to_pylist()
            ],
            note="detectable: the smallest difference the paired t test (5 %, two-sided) "
            "detects with 80 % power at this n and sd; paper: the paper's difference (Tables "
            "6 and 7); seeds needed: for the paper's difference (for the extra links: its "
            "distance from the margin) at 80 % power; TOST p: two one-sided tests at ± the "
            "paper's difference (extra links: ± the margin), p < 0.05 showing the "
            "difference smaller.",
        ),
    ]  # fmt: skip
    if summary.num_rows == 0:
        out[0].not_run = "no paired runs in this study"
    return out


# (table of pipeline.analysis.mechanism, title, columns shown; rows of 'all' vehicles only
# where the table has classes)
MECHANISM_TABLES = (
    ("segment_delays", "Where the time goes: delay per vehicle by signal-to-signal segment",
     ["arm", "share_pct", "route", "segment", "edges", "n_runs", "n_veh", "time_per_veh_s",
      "delay_per_veh_s", "delay_share"]),
    ("approach_service", "Vehicles served per green and greens whose queue clears",
     ["arm", "share_pct", "tls", "approach", "n_runs", "n_greens", "served_per_green_veh",
      "served_per_open_hour_veh", "clear_share"]),
    ("platoon_participation", "Platoons on the platoon links",
     ["arm", "share_pct", "n_runs", "link_edges", "n_cacc_on_links", "n_joined", "join_share",
      "n_platoons", "mean_platoon_size_veh", "max_platoon_size_veh",
      "follower_time_per_joined_s"]),
    ("saturation_pairs", "Saturation headway at the stop bars by leader pair",
     ["arm", "share_pct", "leader_vtype", "vtype", "n_runs", "n_headways",
      "saturation_headway_s", "saturation_flow_veh_per_h"]),
    ("auto_links", "The bottleneck finder's links minus the base links (same seed)",
     ["share_pct", "auto_edges", "route", "vtype", "n_seeds", "mean_base_s", "mean_auto_s",
      "mean_diff_s", "t_low_s", "t_high_s"]),
)  # fmt: skip


def mechanism_report(con: duckdb.DuckDBPyConnection, study_id: str) -> list[ReportTable]:
    """The mechanism tables of one arterial study and the "why" paragraph computed from
    them (pipeline.analysis.mechanism)."""
    from pipeline.analysis import mechanism

    tables = mechanism.mechanism_tables(con)
    sentences = tables["why"].column("sentence").to_pylist()
    key = study_id.replace("_", "-")
    out = []
    for i, (name, title, columns) in enumerate(MECHANISM_TABLES):
        rows = tables[name].to_pylist()
        if "vtype" in tables[name].column_names and name == "segment_delays":
            rows = [r for r in rows if r["vtype"] == "all"]
        table = ReportTable(
            f"{name.replace('_', '-')}-{key}",
            f"{title} — study {study_id}",
            columns,
            rows=[[r[c] for c in columns] for r in rows],
            note=("Why: " + " ".join(sentences)) if i == 0 and sentences else "",
        )
        if not rows:
            table.not_run = f"no rows in study {study_id}"
        out.append(table)
    out.append(_signal_performance(con, study_id, key))
    return out


SIGNAL_PERFORMANCE_COLUMNS = [
    "arm", "share_pct", "device", "phase", "n_runs", "n_cycles", "split_failures_per_hour",
    "percent_aog", "platoon_ratio",
]  # fmt: skip


def _signal_performance(con: duckdb.DuckDBPyConnection, study_id: str, key: str) -> ReportTable:
    """The study in practitioners' terms (ATSPM): split failures per hour and arrivals on
    green at every signal and phase, by arm and share."""
    rows = run_query(con, "arterial_signal_performance").to_pylist()
    table = ReportTable(
        f"signal-performance-{key}",
        f"Split failures per hour and arrivals on green (ATSPM) — study {study_id}",
        SIGNAL_PERFORMANCE_COLUMNS,
        rows=[[r[c] for c in SIGNAL_PERFORMANCE_COLUMNS] for r in rows],
        note="Split failures: green and first 5 s of red both at least 80 % occupied at the "
        "stop-bar presence detectors; arrivals on green at the advance detectors projected to "
        "the stop bar (docs/atspm.md). Per case, n runs (seeds) pooled.",
    )
    if not rows:
        table.not_run = f"no controller view in study {study_id}"
    return table


def _interval(low: float | None, high: float | None) -> str:
    return "-" if low is None else f"[{low:.1f}, {high:.1f}]"


def _verdict_sentence(summary: pa.Table) -> str:
    """How many of the claims the study supports, computed from the table."""
    rows = summary.to_pylist()
    words = [r["verdict"] for r in rows]
    n = {w: words.count(w) for w in ("supports", "contradicts", "cannot tell")}
    rest = len(rows) - sum(n.values())
    return (
        f"Of {len(rows)} claim-route pairs this study supports {n['supports']}, contradicts "
        f"{n['contradicts']} and cannot tell {n['cannot tell']} (partly or mixed: {rest})."
    )


def _table4(con: duckdb.DuckDBPyConnection) -> ReportTable:
    t4 = parameter_table(con, "table4", "Table 4 — macro-model defaults", "macro", published.TABLE4)
    t4.rows.append(["jam density ρ_J (veh/m)", 1 / 9, macro_jam_density(con), "1/(g_min+l)"])
    return t4


def _inline_md(text: str) -> str:
    text = html.escape(text)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", text)


def markdown_to_html(md: str) -> str:
    """Headings, bullet lists (with continuation lines) and paragraphs: enough for the errata."""
    out: list[str] = []
    items: list[str] = []
    para: list[str] = []

    def flush() -> None:
        if items:
            out.append("<ul>" + "".join(f"<li>{_inline_md(i)}</li>" for i in items) + "</ul>")
            items.clear()
        if para:
            out.append(f"<p>{_inline_md(' '.join(para))}</p>")
            para.clear()

    for line in md.splitlines():
        stripped = line.strip()
        heading = re.match(r"^(#{1,6})\s+(.*)$", stripped)
        if heading:
            flush()
            level = min(len(heading.group(1)) + 2, 6)
            out.append(f"<h{level}>{_inline_md(heading.group(2))}</h{level}>")
        elif stripped.startswith(("- ", "* ")):
            if para:
                flush()
            items.append(stripped[2:])
        elif not stripped:
            flush()
        elif items and line.startswith((" ", "\t")):
            items[-1] += " " + stripped
        else:
            para.append(stripped)
    flush()
    return "\n".join(out)


CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1300px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
th { background: #eee; } td.text { text-align: left; }
td.notrun { color: #999; font-style: italic; } td.match { background: #e3f6e3; }
td.mismatch { background: #fbe3e3; } .notrun { color: #999; font-style: italic; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; border: 1px solid #ddd; }
code { background: #f4f4f4; padding: 0 0.2em; } .note { color: #555; font-size: 0.9em; }
pre { background: #f8f8f8; padding: 0.5em; }
"""


def _table_html(t: ReportTable) -> str:
    parts = [f'<h3 id="{t.key}">{html.escape(t.title)}</h3>']
    if t.not_run:
        parts.append(f'<p class="notrun">{NOT_RUN}: {html.escape(t.not_run)}</p>')
    parts.append("<table><thead><tr>")
    parts += [f"<th>{html.escape(c)}</th>" for c in t.columns]
    parts.append("</tr></thead><tbody>")
    for row in t.rows:
        parts.append("<tr>")
        for i, cell in enumerate(row):
            col = t.columns[i] if i < len(t.columns) else ""
            cls = "notrun" if cell is None else ("text" if isinstance(cell, str) else "")
            if col.endswith(" ours") and cell is not None and i > 0:
                paper = row[i - 1]
                if isinstance(paper, (int, float)) and isinstance(cell, (int, float)):
                    cls = "match" if cell == paper else "mismatch"
            parts.append(f'<td class="{cls}">{html.escape(_fmt(cell))}</td>')
        parts.append("</tr>")
    parts.append("</tbody></table>")
    if t.note:
        parts.append(f'<p class="note">{html.escape(t.note)}</p>')
    return "".join(parts)


def _figure_html(f: ReportFigure) -> str:
    title = f'<h3 id="fig-{f.name}">{html.escape(f.name)} ({html.escape(f.paper_label)})</h3>'
    if f.png is None:
        return f'{title}<p class="notrun">{NOT_RUN}: {html.escape(f.not_run or "")}</p>'
    data = base64.b64encode(f.png).decode("ascii")
    return (
        f'{title}<figure><img alt="{html.escape(f.name)}" src="data:image/png;base64,{data}">'
        f"<figcaption>{html.escape(f.caption)}</figcaption></figure>"
    )


def _choices() -> list[str]:
    """The "Choices" paragraphs of the figures' and the report's module docstrings."""
    out = []
    for doc in (figures.__doc__ or "", __doc__ or ""):
        if "Choices" in doc:
            out.append(doc[doc.index("Choices") :].strip())
    return out


NO_FIGURES_HTML = (
    "<p>Not drawn: this report was written with <code>--no-figures</code>. "
    "<code>acclab report</code> without it draws them; <code>acclab plot all</code> writes "
    "them as PNG files.</p>"
)


def render_html(report: Report) -> str:
    toc = "".join(f'<li><a href="#{t.key}">{html.escape(t.title)}</a></li>' for t in report.tables)
    return "\n".join(
        [
            "<!DOCTYPE html>",
            '<html lang="en"><head><meta charset="utf-8">',
            "<title>acclab — reproduction report</title>",
            f"<style>{CSS}</style></head><body>",
            "<h1>acclab — reproduction report</h1>",
            "<p>ACC/CACC throughput at signalized intersections: the paper's tables and "
            "figures beside ours, from the run store.</p>",
            f"<p>Generated {html.escape(report.generated_at)} by code version "
            f"<code>{html.escape(report.code_version)}</code>.</p>",
            f"<h2>Tables</h2><ul>{toc}</ul>",
            *[_table_html(t) for t in report.tables],
            "<h2>Figures</h2>",
            *[_figure_html(f) for f in report.figures],
            *([] if report.figures_drawn else [NO_FIGURES_HTML]),
            "<h2>Conventions</h2>",
            _table_html(report.conventions),
            "<h3>Choices of the figures and of this report</h3>",
            *[f"<pre>{html.escape(text)}</pre>" for text in _choices()],
            "<h2>Errata and facts found while checking the paper</h2>",
            markdown_to_html(report.notes_markdown),
            "<h2>Runs and code version</h2>",
            _table_html(report.runs),
            "</body></html>",
        ]
    )


def write_report(
    data_dir: Path,
    out_path: Path | str,
    *,
    where: str | None = None,
    studies: dict[str, str] | None = None,
    built: Report | None = None,
    progress: Callable[[str], None] | None = None,
    figures: bool = True,
) -> Path:
    """``acclab report --out f.html``: write the self-contained HTML report; return its path.

    ``built`` reuses a :func:`build_report` result instead of building it again;
    ``figures=False`` leaves the figures out (the tables only, seconds sooner; the report
    says so where the figures would be).
    """
    out = Path(out_path)
    source = report_figures if figures else None
    text = render_html(
        built
        or build_report(
            data_dir, where=where, studies=studies, progress=progress, figure_source=source
        )
    )
    write_text(out, text, "report")  # pipeline.outputs.files: temp file, fsync, rename
    return out
