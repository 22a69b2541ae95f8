"""PNG figures of the paper's plots, from the catalog only (``acclab plot NAME --out DIR``).

Every figure reads one study (``FigureSpec.study``, see ``pipeline.store.studies``): ``plot``
opens a catalog restricted to exactly that study's batches, and a figure whose study is
missing, incomplete or stale is skipped with one line naming the command that produces
it. Within its study every panel has exactly one run or case; a figure never picks "the
first run that matches" (two candidates for one panel are an error).

Every figure function takes a DuckDB connection with the catalog views (``runs``,
``steps``, ``events``, ``links``) and an output directory, writes one PNG and returns its
path. A figure that shows a metric reads its view (``queries/final``: throughput, headways,
penetration, equilibrium, macro_contours, queue_lengths, travel_times), never its SQL text;
raw data (trajectories, macro fields, the acceleration at a crossing) comes from the files
of ``queries/figures`` (``pipeline.sql.loader.run_query``, parameters as DuckDB variables).
A figure whose runs are missing raises :class:`FigureDataError` with a one-line message
naming the runs it needs.

Choices (docs/figures.md has the list of figures):
- The paper's default case is a_max = 1.5 m/s² and no equipped vehicle (share 0), from
  the ``table3`` study.
- The ACC-portion figures draw, from the ``penetration`` study, the 0 % and 100 % runs
  and ordering 0 (replicate 0) of the 50 % random-placement case: one realization, as the
  paper's figure shows one.
- "First ten vehicles" are veh_id 0-9 (0 is the head of the queue).
- Point-measurement gap panels leave out the first vehicle across the detector: its leader
  is the virtual blocking vehicle 304 m ahead (red light) or none (free road).
- The acceleration at a detector crossing is the vehicle's acceleration at the last
  recorded step at or before the crossing time (an ASOF join on ``steps``); runs stored
  without a steps log (the penetration sweep's default) have no acceleration: their figure
  has three panels (flow, gap, speed) and a note, never an empty one.
- The equilibrium lines are named: the free-road equilibrium flow 60/θ(λ) and, red light,
  the link's storage capacity (each its own line: the throughput reaches at most the smaller);
  the ACC-portion figures' reference lines are the equilibrium flows at 0 %, 100 % ACC and
  100 % CACC, each with its legend entry.
- Paired differences: a point whose interval is unknown (one seed) is drawn alone with
  "n = 1" in its legend entry, never as an interval of zero width.
- Contours use a perceptually uniform colormap (``CONTOUR_CMAP``, viridis).
- Throughput against share is ``penetration.sql``'s median over the orderings of each
  case of the ``penetration`` study (n = orderings in the caption); share 0 is drawn in both
  the ACC and the CACC panels (it has no equipped vehicle).
- Macro contours: the ``default`` variant of the ``macro`` study (its role says so).
- Queues: per case of the ``arterial`` study, the run of the study's first seed with
  platoons on the base links (the study holds every seed; the figure shows one each).
- The equilibrium curve is ``equilibrium.sql`` over the figure's study (one parameter set).
- Macro speed contours leave empty links blank (``macro_contours.sql``: speed_mps is null).
- Every figure is drawn at a fixed size (``FIG_SIZE_IN`` at ``DPI``) so its pixel size is
  known: 1500 x 1000 px.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import duckdb
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from pipeline.analysis import paper
from pipeline.errors import AcclabError
from pipeline.outputs.files import atomic_target
from pipeline.sql.loader import run_metric, run_query

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FIG_SIZE_IN = (15.0, 10.0)
DPI = 100
MODEL_COLORS = {"gipps": "tab:blue", "iidm": "tab:orange", "helly": "tab:green"}
EXPERIMENT_TITLES = {"free_road": "free road ahead", "red_light": "red light ahead"}
# the reference lines of the ACC-portion figures: (kind, share, legend name, line style)
EQUILIBRIUM_REFERENCES = (
    ("acc", 0.0, "0 %", ":"),
    ("acc", 1.0, "100 % ACC", "--"),
    ("cacc", 1.0, "100 % CACC", "-."),
)
CONTOUR_CMAP = "viridis"  # perceptually uniform (the paper's figure uses jet)
FIRST_VEHICLES = 10
MACRO_HINT = "`acclab reproduce macro`"
SUMO_HINT = "`acclab reproduce arterial`"


class FigureDataError(AcclabError, ValueError):
    """The runs a figure needs are not in the catalog (one-line message says which)."""


def _new_figure() -> Figure:
    # matplotlib is imported when a figure is drawn, not with the CLI (a second of start-up)
    from matplotlib.figure import Figure

    return Figure(figsize=FIG_SIZE_IN, dpi=DPI)


def _save(fig: Figure, out_dir: Path | str, name: str) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.png"
    with atomic_target(path, "figure") as tmp:  # pipeline.outputs.files: temp file, then rename
        fig.savefig(tmp, dpi=DPI, format="png")
    return path


def _require_columns(tbl: pa.Table, columns: tuple[str, ...], source: str) -> None:
    missing = [c for c in columns if c not in tbl.column_names]
    if missing:
        raise FigureDataError(f"{source} has no column(s) {', '.join(missing)}")


def _col(tbl: pa.Table, name: str) -> np.ndarray:
    return np.asarray(tbl.column(name).to_pylist(), dtype=np.float64)


def baseline_runs(
    con: duckdb.DuckDBPyConnection, experiment: str, a_max: float = paper.DEFAULT_A_MAX_MPS2
) -> dict[str, str]:
    """{model: run_id} of the micro runs without equipped vehicles for one experiment and
    a_max: exactly one per model in the study, else a FigureDataError."""
    tbl = run_query(con, "baseline_runs", variables={"experiment": experiment, "a_max": a_max})
    return _unique(tbl, "model", f"{experiment}, a_max {a_max}, share 0")


def _unique(tbl: pa.Table, key: str, what: str) -> dict:
    """{key: the one run id} from rows (key, run_ids); two runs for one panel is an error."""
    out = {}
    for row in tbl.to_pylist():
        if len(row["run_ids"]) != 1:
            raise FigureDataError(
                f"{what}, {key} {row[key]}: {len(row['run_ids'])} runs for one panel "
                f"({', '.join(row['run_ids'][:3])}); a figure draws one"
            )
        out[row[key]] = row["run_ids"][0]
    return out


def _need_models(found: dict[str, str], what: str, experiment: str, hint: str) -> list[str]:
    models = [m for m in paper.MODELS if m in found]
    if not models:
        raise FigureDataError(
            f"no {experiment} micro runs ({what}) in the catalog: run `acclab reproduce {hint}` "
            "first"
        )
    return models


# --- trajectories, speeds, accelerations of the first ten vehicles -----------------------


def trajectories(
    con: duckdb.DuckDBPyConnection, out_dir: Path | str, experiment: str = "free_road"
) -> Path:
    """Paper figs. trajectories-free / -stop: x, v, a of the first ten vehicles, per model."""
    runs = baseline_runs(con, experiment)
    models = _need_models(runs, "a_max 1.5, no ACC/CACC", experiment, "throughput")
    fig = _new_figure()
    axes = fig.subplots(3, len(models), sharex=True, squeeze=False)
    for j, model in enumerate(models):
        tbl = run_query(
            con,
            "trajectory_steps",
            variables={"run_id": runs[model], "first_vehicles": FIRST_VEHICLES},
        )
        if tbl.num_rows == 0:
            raise FigureDataError(f"run {runs[model]} has no steps log (record_every = 0?)")
        veh = np.asarray(tbl.column("veh_id").to_pylist())
        t_s = _col(tbl, "t")
        for i, (q, label) in enumerate((("x", "x (m)"), ("v", "v (m/s)"), ("a", "a (m/s²)"))):
            values = _col(tbl, q)
            ax = axes[i][j]
            for vid in np.unique(veh):
                sel = veh == vid
                ax.plot(t_s[sel], values[sel], lw=1.0, label=f"veh {vid}")
            if q == "x":
                ax.axhline(0.0, color="black", lw=1.5)
                ax.set_title(f"{model} — {EXPERIMENT_TITLES.get(experiment, experiment)}")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[-1][j].set_xlabel("t (s)")
    axes[0][0].legend(fontsize=7, ncol=2)
    return _save(fig, out_dir, f"trajectories_{experiment}")


# --- point measurements at the detector ----------------------------------------------------


def _crossings(
    con: duckdb.DuckDBPyConnection, run_ids: list[str], detector: str = "x0"
) -> pa.Table:
    """headways.sql rows of the given runs, with the acceleration at the crossing (ASOF)."""
    if not run_ids:
        return pa.table({})
    return run_query(
        con, "detector_crossings", variables={"run_ids": run_ids, "detector": detector}
    )


def equilibrium_curve(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """The equilibrium flow against share, from ``equilibrium.sql`` over one study.

    That query has one curve per parameter set (tau, g_min, v_max, l, Delta) of the runs it
    sees; a study has one, and two are an error rather than a choice. Output: experiment,
    kind, share, headway_s, free_flow_veh_per_min, storage_veh, veh_per_min, veh_per_h.
    """
    tbl = run_query(con, "equilibrium_curve")
    if tbl.num_rows and max(tbl.column("parameter_sets").to_pylist()) > 1:
        raise FigureDataError(
            "equilibrium curve: the runs hold several parameter sets (tau, g_min, ...); "
            "select one study"
        )
    return tbl


def equilibrium_flow_vph(
    con: duckdb.DuckDBPyConnection, kind: str = "acc", share: float = 0.0
) -> float | None:
    """Free-road equilibrium flow (veh/h) at one share, from the equilibrium SQL."""
    for r in equilibrium_curve(con).to_pylist():
        if r["experiment"] == "free_road" and r["kind"] == kind and abs(r["share"] - share) < 1e-9:
            return float(r["veh_per_h"])
    return None


POINT_PANELS = (
    ("flow_vph", "flow (veh/h)"),
    ("gap", "gap to leader (m)"),
    ("v", "speed (m/s)"),
    ("a", "acceleration (m/s²)"),
)
NO_ACCEL_NOTE = "acceleration not shown: the runs were stored without a steps log"


def _has_accel(tbl: pa.Table) -> bool:
    """Whether any crossing has an acceleration (runs stored without a steps log have none)."""
    return tbl.num_rows > 0 and tbl.column("a").null_count < tbl.num_rows


def _point_panels(fig: Figure, with_accel: bool = True) -> list:
    """Flow, gap, speed and (when the runs have a steps log) acceleration per crossing: four
    panels, or three with a note when no acceleration is known (never an empty panel)."""
    panels = POINT_PANELS if with_accel else POINT_PANELS[:3]
    if with_accel:
        axes = list(fig.subplots(2, 2, sharex=True).ravel())
        bottom = axes[2:]
    else:
        axes = list(fig.subplots(3, 1, sharex=True).ravel())
        bottom = axes[2:]
        fig.text(0.5, 0.01, NO_ACCEL_NOTE, ha="center", color="gray")
    for ax, (_, label) in zip(axes, panels, strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in bottom:
        ax.set_xlabel("crossing time t (s)")
    return axes


def _plot_points(axes: list, tbl: pa.Table, label: str, color: str | None, marker: str) -> None:
    t_s = _col(tbl, "t")
    head = _col(tbl, "position") == 1
    for ax, (q, _) in zip(axes, POINT_PANELS, strict=False):
        values = _col(tbl, q)
        if q == "gap":  # the head's leader is the virtual blocking vehicle (or none)
            values = np.where(head, np.nan, values)
        ax.plot(t_s, values, marker=marker, ms=4, lw=0.6, color=color, label=label)


def detector_points(
    con: duckdb.DuckDBPyConnection, out_dir: Path | str, experiment: str = "free_road"
) -> Path:
    """Paper figs. model-comparison-free / -stop: flow, gap, speed, a per crossing at x0."""
    runs = baseline_runs(con, experiment)
    models = _need_models(runs, "a_max 1.5, no ACC/CACC", experiment, "throughput")
    data = _crossings(con, [runs[m] for m in models])
    fig = _new_figure()
    axes = _point_panels(fig, _has_accel(data))
    for model in models:
        sel = data.filter(pc.equal(data["run_id"], runs[model]))
        _plot_points(axes, sel, model, MODEL_COLORS[model], "o")
    f_eq = equilibrium_flow_vph(con)
    if f_eq is not None:
        axes[0].axhline(f_eq, color="red", lw=1.5, label=f"equilibrium {f_eq:.0f} veh/h")
    axes[0].legend()
    fig.suptitle(f"Detector at the first signal — {EXPERIMENT_TITLES.get(experiment)}")
    return _save(fig, out_dir, f"detector_{experiment}")


def amax_comparison(con: duckdb.DuckDBPyConnection, out_dir: Path | str) -> Path:
    """Paper fig. acceleration-comparison: flow per crossing for a_max 0.8, 1.5, 2.5."""
    found = {
        (exp, a): baseline_runs(con, exp, a)
        for exp in paper.EXPERIMENTS
        for a in paper.A_MAX_VALUES
    }
    if not any(found.values()):
        raise FigureDataError(
            "no micro runs for a_max 0.8/1.5/2.5 in the catalog: run `acclab reproduce "
            "throughput` first"
        )
    all_runs = [r for runs in found.values() for r in runs.values()]
    data = _crossings(con, all_runs)
    fig = _new_figure()
    axes = fig.subplots(2, 3, sharex=True, sharey=True, squeeze=False)
    f_eq = equilibrium_flow_vph(con)
    for i, exp in enumerate(paper.EXPERIMENTS):
        for j, model in enumerate(paper.MODELS):
            ax = axes[i][j]
            for a_max, marker in zip(paper.A_MAX_VALUES, ("o", "s", "^"), strict=True):
                run = found[(exp, a_max)].get(model)
                if run is None:
                    continue
                sel = data.filter(pc.equal(data["run_id"], run))
                ax.plot(
                    _col(sel, "t"),
                    _col(sel, "flow_vph"),
                    marker=marker,
                    ms=4,
                    lw=0.6,
                    label=f"a_max {a_max} m/s²",
                )
            if f_eq is not None:
                ax.axhline(f_eq, color="red", lw=1.2)
            ax.set_title(f"{model} — {EXPERIMENT_TITLES[exp]}")
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel("flow (veh/h)")
            if i == 1:
                ax.set_xlabel("crossing time t (s)")
    axes[0][0].legend()
    return _save(fig, out_dir, "amax_comparison")


def acc_portion_points(
    con: duckdb.DuckDBPyConnection,
    out_dir: Path | str,
    experiment: str = "free_road",
    model: str = "iidm",
) -> Path:
    """Paper figs. acc-portion-free / -stop: point measurements at 0, 50, 100 % ACC / CACC."""
    tbl = run_query(
        con,
        "acc_portion_runs",
        variables={"experiment": experiment, "model": model, "a_max": paper.DEFAULT_A_MAX_MPS2},
    )
    chosen = _unique(tbl, "case_label", f"{experiment} {model}")
    cases = []
    for label, run_id in chosen.items():
        kind, share = label.split(" ")
        cases.append({"kind": kind, "share": float(share), "run_id": run_id})
    if len(cases) < 2:
        raise FigureDataError(
            f"no {experiment} {model} runs with 50/100 % ACC or CACC in the catalog: run "
            "`acclab reproduce penetration` first"
        )
    data = _crossings(con, [c["run_id"] for c in cases])
    fig = _new_figure()
    axes = _point_panels(fig, _has_accel(data))
    markers = {"none": "o", "acc": "s", "cacc": "^"}
    for case in cases:
        sel = data.filter(pc.equal(data["run_id"], case["run_id"]))
        label = "0 %" if case["kind"] == "none" else f"{case['share']:.0%} {case['kind'].upper()}"
        _plot_points(axes, sel, label, None, markers.get(case["kind"], "o"))
    # the free-road equilibrium flows of the three homogeneous cases, each with its entry
    for kind, share, name, style in EQUILIBRIUM_REFERENCES:
        f_eq = equilibrium_flow_vph(con, kind, share)
        if f_eq is not None:
            label = f"free-road equilibrium, {name}: {f_eq:.0f} veh/h"
            axes[0].axhline(f_eq, color="red", lw=1.0, ls=style, label=label)
    axes[0].legend()
    fig.suptitle(f"{model}, {EXPERIMENT_TITLES.get(experiment)}: detector at the first signal")
    return _save(fig, out_dir, f"acc_portion_{experiment}")


# --- throughput against share ----------------------------------------------------------------


def throughput_by_share(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """Median, quartiles and n (orderings) of veh/min per (experiment, model, kind, share)
    at a_max 1.5, from the ``penetration`` view over one study: one case per cell (random
    placements and the share-0 baseline), else a FigureDataError."""
    tbl = run_query(con, "throughput_by_share", variables={"a_max": paper.DEFAULT_A_MAX_MPS2})
    if tbl.num_rows and max(tbl.column("cases_in_cell").to_pylist()) > 1:
        raise FigureDataError(
            "throughput against share: the selection holds several configurations for one "
            "cell (see `acclab analyze metric penetration`); a figure draws one"
        )
    return tbl


EQUILIBRIUM_LABEL = "equilibrium flow 60/θ(λ)"
CAPACITY_LABEL = "link capacity kΔ/(λg′ + (1 − λ)g_min + l)"


def throughput_share(con: duckdb.DuckDBPyConnection, out_dir: Path | str) -> Path:
    """Paper fig. acc-cacc-per-model: throughput against ACC / CACC share, four panels.

    Lines are the medians over orderings, bands the quartiles (q1-q3)."""
    data = throughput_by_share(con)
    if data.num_rows == 0:
        raise FigureDataError(
            "no micro runs with a_max 1.5 in the catalog: run `acclab reproduce penetration` first"
        )
    eq = equilibrium_curve(con)
    fig = _new_figure()
    axes = fig.subplots(2, 2, sharex=True, sharey=True, squeeze=False)
    rows = data.to_pylist()
    eq_rows = eq.to_pylist()
    for i, kind in enumerate(("acc", "cacc")):
        for j, exp in enumerate(paper.EXPERIMENTS):
            ax = axes[i][j]
            for model in paper.MODELS:
                pts = sorted(
                    (r["share"], r["median_veh_per_min"], r["q1_veh_per_min"], r["q3_veh_per_min"])
                    for r in rows
                    if r["experiment"] == exp and r["kind"] == kind and r["model"] == model
                )
                if pts:
                    s, v, q1, q3 = zip(*pts, strict=True)
                    ax.plot(
                        np.array(s) * 100, v, marker="o", color=MODEL_COLORS[model], label=model
                    )
                    # the spread over orderings: quartiles of the vehicle count
                    ax.fill_between(
                        np.array(s) * 100, q1, q3, color=MODEL_COLORS[model], alpha=0.15, lw=0
                    )
            curve = sorted(
                (r["share"], r["free_flow_veh_per_min"], r["storage_veh"])
                for r in eq_rows
                if r["experiment"] == exp and r["kind"] == kind
            )
            if curve:
                s, free, storage = (np.array(v, dtype=float) for v in zip(*curve, strict=True))
                # both bounds, each named: the equilibrium flow and (red light) the link's
                # storage; the throughput can reach at most the smaller one
                ax.plot(s * 100, free, color="red", lw=1.5, ls="--", label=EQUILIBRIUM_LABEL)
                if not np.all(np.isnan(storage)):
                    ax.plot(s * 100, storage, color="purple", lw=1.5, ls=":",
                            label=CAPACITY_LABEL)  # fmt: skip
            ax.set_title(f"{kind.upper()} — {EXPERIMENT_TITLES[exp]}")
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel("throughput (veh/min)")
            ax.set_xlabel(f"{kind.upper()} share (%)")  # every panel: its own kind's share
            ax.tick_params(labelbottom=True)
            ax.legend(fontsize=8)
    return _save(fig, out_dir, "throughput_share")


# --- macro contours --------------------------------------------------------------------------


def macro_contours(
    con: duckdb.DuckDBPyConnection, out_dir: Path | str, model: str = "iidm"
) -> Path:
    """Paper fig. macro-contours: flow (top) and speed (bottom), red light, three a_max.

    Reads ``macro_contours.sql`` (flow_vph, speed_mps: null where a link is empty).
    """
    candidates = run_query(con, "macro_contour_runs", variables={"model": model})
    chosen = _unique(candidates, "a_max", f"macro {model} red light (default variant)")
    tbl = run_query(con, "macro_contour_cells", variables={"run_ids": list(chosen.values())})
    if tbl.num_rows == 0:
        raise FigureDataError(
            f"no red_light {model} macro runs in the catalog: run {MACRO_HINT} first"
        )
    a_values = sorted(set(tbl.column("a_max").to_pylist()))
    fig = _new_figure()
    axes = fig.subplots(2, len(a_values), squeeze=False, sharex=True, sharey=True)
    for j, a_max in enumerate(a_values):
        sel = tbl.filter(pc.equal(tbl["a_max"], a_max))
        t_s, x_m = _col(sel, "t"), _col(sel, "x_m")
        tu, ti = np.unique(t_s, return_inverse=True)
        xu, xi = np.unique(x_m, return_inverse=True)
        for i, (q, label) in enumerate(
            (("flow_vph", "flow (veh/h)"), ("speed_mps", "speed (m/s)"))
        ):
            grid = np.full((len(xu), len(tu)), np.nan)
            grid[xi, ti] = _col(sel, q)
            ax = axes[i][j]
            mesh = ax.pcolormesh(tu, xu, grid, shading="nearest", cmap=CONTOUR_CMAP)
            fig.colorbar(mesh, ax=ax, label=label)
            ax.set_title(f"{label.split(' ')[0]}, a_max {a_max} m/s²")
            if j == 0:
                ax.set_ylabel("x (m from the first signal)")
            if i == 1:
                ax.set_xlabel("t (s)")
    return _save(fig, out_dir, "macro_contours")


# --- SUMO: queues and travel times -------------------------------------------------------------

QUEUE_COLUMNS = ("run_id", "approach", "cycle_start_s", "max_halting_veh", "residual_veh")
TRAVEL_TIME_COLUMNS = ("share_pct", "class", "a_acc_s", "a_cacc_s", "b_acc_s", "b_cacc_s")


def _run_label(kind: str | None, share: float | None) -> str:
    if not share:
        return "0 %"
    return f"{share:.0%} {(kind or '').upper()}"


def queue_dynamics(
    con: duckdb.DuckDBPyConnection, out_dir: Path | str, approach: str | None = None
) -> Path:
    """Paper fig. queues: halting vehicles per signal cycle at the bottleneck approach.

    Reads ``queue_lengths.sql``. Without ``approach`` the bottleneck is the approach with the
    longest run of cycles whose green does not serve the queue (``uncleared_streak``), the
    paper's test.
    """
    tbl = run_query(con, "queue_dynamics", variables={"approach": approach})
    _require_columns(tbl, QUEUE_COLUMNS, "queue_lengths.sql")
    if tbl.num_rows == 0:
        raise FigureDataError(
            f"no SUMO runs with queue lengths in the catalog: run {SUMO_HINT} first"
        )
    return draw_queue_dynamics(tbl, out_dir)


def draw_queue_dynamics(tbl: pa.Table, out_dir: Path | str) -> Path:
    """Draw queue_lengths rows (run_id, approach, cycle_start_s, max_halting_veh,
    residual_veh, kind, share): per cycle the most halting vehicles and those still halting
    when the green ends (not served), one line per run."""
    fig = _new_figure()
    ax_max, ax_min = fig.subplots(2, 1, sharex=True)
    rows = tbl.to_pylist()
    seen: set[str] = set()
    for run_id in dict.fromkeys(r["run_id"] for r in rows):
        sel = [r for r in rows if r["run_id"] == run_id]
        label = _run_label(sel[0].get("kind"), sel[0].get("share"))
        t_s = [r["cycle_start_s"] for r in sel]
        lines = ax_max.step(
            t_s,
            [r["max_halting_veh"] for r in sel],
            where="post",
            lw=0.9,
            label=None if label in seen else label,
        )
        ax_min.step(
            t_s,
            [r["residual_veh"] for r in sel],
            where="post",
            lw=0.9,
            color=lines[0].get_color(),
        )
        seen.add(label)
    approach = rows[0]["approach"] if rows else ""
    ax_max.set_title(f"queue at approach {approach}: most halting vehicles per cycle")
    ax_min.set_title("halting vehicles when the green ends (> 0: the queue is not served)")
    for ax in (ax_max, ax_min):
        ax.set_ylabel("halting vehicles")
        ax.grid(alpha=0.3)
    ax_max.legend(fontsize=8)
    ax_min.set_xlabel("cycle start t (s)")
    return _save(fig, out_dir, "queues")


def travel_times_table(
    con: duckdb.DuckDBPyConnection, platoon_links: str | None = None
) -> pa.Table:
    """``travel_times.sql`` rows (paper Table 6 layout), optionally for other platoon links."""
    variables = None if platoon_links is None else {"platoon_links": platoon_links}
    tbl = run_metric(con, "travel_times", variables=variables)  # restores it after
    _require_columns(tbl, TRAVEL_TIME_COLUMNS, "travel_times.sql")
    return tbl


def travel_times(con: duckdb.DuckDBPyConnection, out_dir: Path | str) -> Path:
    """Paper table travel-times as bars: mean travel time by route, class and share."""
    tbl = travel_times_table(con)
    if tbl.num_rows == 0:
        raise FigureDataError(
            f"no SUMO runs with travel times in the catalog: run {SUMO_HINT} first"
        )
    return draw_travel_times(tbl, out_dir)


def draw_travel_times(tbl: pa.Table, out_dir: Path | str) -> Path:
    """Bars of travel_times.sql rows: one panel per route, groups by share, bars per
    (ACC/CACC, class). Rows of one configuration only (one study): several are an error."""
    rows = tbl.to_pylist()
    configs = {(r.get("scenario"), r.get("model"), r.get("context_id")) for r in rows}
    if len(configs) > 1:
        raise FigureDataError(
            f"travel times: the selection holds {len(configs)} configurations; a figure draws one"
        )
    shares = sorted({r["share_pct"] for r in rows})
    classes = [c for c in ("ordinary", "equipped", "all") if any(r["class"] == c for r in rows)]
    fig = _new_figure()
    axes = fig.subplots(1, 2, squeeze=False, sharey=True)[0]
    bars = [(k, c) for k in ("acc", "cacc") for c in classes]
    width = 0.8 / max(len(bars), 1)
    for ax, route in zip(axes, ("a", "b"), strict=True):
        for b_idx, (kind, vclass) in enumerate(bars):
            heights = [
                next(
                    (
                        r[f"{route}_{kind}_s"]
                        for r in rows
                        if r["share_pct"] == s and r["class"] == vclass
                    ),
                    None,
                )
                for s in shares
            ]
            ax.bar(
                np.arange(len(shares)) + b_idx * width,
                [np.nan if h is None else h for h in heights],
                width=width,
                label=f"{kind.upper()} {vclass}",
            )
        ax.set_xticks(np.arange(len(shares)) + 0.4 - width / 2)
        ax.set_xticklabels([f"{s:.0f} %" for s in shares])
        ax.set_title(f"route {route.upper()}")
        ax.set_xlabel("[C]ACC share")
        ax.set_ylabel("mean travel time (s)")
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    return _save(fig, out_dir, "travel_times")


PAIRED_COMPARISONS = (
    ("acc_vs_0", "ACC - 0 %"),
    ("cacc_vs_acc", "CACC - ACC"),
    ("extra_vs_base", "CACC extra - base links"),
)


def paired_differences(con: duckdb.DuckDBPyConnection, out_dir: Path | str) -> Path:
    """The study's same-seed differences with their 95 % intervals (paired t as bars,
    bootstrap as ticks): CACC - ACC, extra - base links, ACC - 0 %, per route group."""
    from pipeline.analysis.paired import paired_intervals

    tbl = paired_intervals(con)
    rows = [r for r in tbl.to_pylist() if r["class"] == "all"]
    if not rows:
        raise FigureDataError(f"no paired SUMO runs in the catalog: run {SUMO_HINT} first")
    if len({r["context_id"] for r in rows}) > 1:
        raise FigureDataError("paired differences: the selection holds several studies")
    return draw_paired_differences(rows, out_dir)


def _finite(value: object) -> bool:
    return value is not None and bool(np.isfinite(float(value)))  # type: ignore[arg-type]


def draw_paired_differences(rows: list[dict[str, Any]], out_dir: Path | str) -> Path:
    """Draw paired_intervals rows of class 'all' (share_pct, route, comparison, mean_diff_s,
    t_low_s, t_high_s, boot_low_s, boot_high_s, n_seeds): one panel per route group. A point
    whose interval is known (n >= 2 seeds) gets its t interval as a bar and the bootstrap's
    bounds as ticks; a point without one (n = 1) is drawn alone, hollow, and its legend entry
    says n = 1: never an interval of zero width."""
    routes = sorted({r["route"] for r in rows})
    fig = _new_figure()
    axes = fig.subplots(1, max(len(routes), 1), squeeze=False, sharey=True)[0]
    for ax, route in zip(axes, routes, strict=False):
        for k, (comparison, label) in enumerate(PAIRED_COMPARISONS):
            pts = sorted(
                (r for r in rows if r["route"] == route and r["comparison"] == comparison),
                key=lambda r: r["share_pct"],
            )
            if not pts:
                continue
            color = f"C{k}"
            known = [r for r in pts if _finite(r["t_low_s"]) and _finite(r["t_high_s"])]
            alone = [r for r in pts if r not in known]
            if known:
                x = np.array([r["share_pct"] for r in known], dtype=float) + (k - 1) * 2.5
                mean = np.array([r["mean_diff_s"] for r in known], dtype=float)
                lo = np.array([r["t_low_s"] for r in known], dtype=float)
                hi = np.array([r["t_high_s"] for r in known], dtype=float)
                n_min = min(r["n_seeds"] for r in known)
                ax.errorbar(x, mean, yerr=np.vstack([mean - lo, hi - mean]), fmt="o",
                            capsize=4, color=color,
                            label=f"{label}, t 95 % (n ≥ {n_min})")  # fmt: skip
                boot = [(xi, r) for xi, r in zip(x, known, strict=True)
                        if _finite(r["boot_low_s"]) and _finite(r["boot_high_s"])]  # fmt: skip
                if boot:
                    bx = [b[0] for b in boot]
                    ax.plot(bx, [b[1]["boot_low_s"] for b in boot], "_", color="black", ms=10)
                    ax.plot(bx, [b[1]["boot_high_s"] for b in boot], "_", color="black", ms=10)
            if alone:
                x = np.array([r["share_pct"] for r in alone], dtype=float) + (k - 1) * 2.5
                ns = ", ".join(str(n) for n in sorted({r["n_seeds"] for r in alone}))
                ax.plot(x, [r["mean_diff_s"] for r in alone], "o", mfc="none", color=color,
                        label=f"{label}, n = {ns}: no interval")  # fmt: skip
        ax.axhline(0.0, color="black", lw=1)
        shares = sorted({r["share_pct"] for r in rows if r["route"] == route})
        if shares:  # ticks at the study's shares only (the points are dodged around them)
            ax.set_xticks(shares)
            ax.set_xlim(min(shares) - 10, max(shares) + 10)
        ax.set_title(f"route {route}: mean same-seed difference, t (bars) and bootstrap (-) 95 %")
        ax.set_xlabel("equipped share (%)")
        ax.set_ylabel("travel time difference (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, out_dir, "paired_differences")


SIGNAL_PERFORMANCE_ARMS = (
    ("acc", "ACC"), ("cacc_base", "CACC, base links"), ("cacc_extra", "CACC, extra links"),
)  # fmt: skip
SIGNAL_PERFORMANCE_PANELS = 3  # the signal phases with the most split failures per hour


def signal_performance(con: duckdb.DuckDBPyConnection, out_dir: Path | str) -> Path:
    """A SUMO study in practitioners' terms: split failures per hour and arrivals on green
    against the equipped share, one line per arm (the 0 % case shared), for the signal
    phases with the most split failures per hour in any case of the study (ATSPM measures
    of ``arterial_signal_performance``; docs/atspm.md)."""
    rows = run_query(con, "arterial_signal_performance").to_pylist()
    if not rows:
        raise FigureDataError(
            f"no SUMO runs with a controller view in the catalog: run {SUMO_HINT} first"
        )
    return draw_signal_performance(rows, out_dir)


def draw_signal_performance(rows: list[dict[str, Any]], out_dir: Path | str) -> Path:
    """Draw arterial_signal_performance rows (arm, share_pct, device, phase, n_runs,
    split_failures_per_hour, percent_aog): a row of two panels per signal phase, for the
    ``SIGNAL_PERFORMANCE_PANELS`` phases whose largest split failures per hour are highest
    (ties by signal and phase name)."""
    worst: dict[tuple[str, int], float] = {}
    for r in rows:
        key = (r["device"], r["phase"])
        worst[key] = max(worst.get(key, 0.0), r["split_failures_per_hour"] or 0.0)
    chosen = sorted(worst, key=lambda k: (-worst[k], k))[:SIGNAL_PERFORMANCE_PANELS]
    fig = _new_figure()
    axes = fig.subplots(len(chosen), 2, squeeze=False, sharex=True)
    for (ax_sf, ax_aog), (device, phase) in zip(axes, chosen, strict=True):
        sel = [r for r in rows if (r["device"], r["phase"]) == (device, phase)]
        zero = [r for r in sel if r["arm"] == "none"]
        for k, (arm, label) in enumerate(SIGNAL_PERFORMANCE_ARMS):
            pts = sorted(zero + [r for r in sel if r["arm"] == arm],
                         key=lambda r: r["share_pct"])  # fmt: skip
            if len(pts) == len(zero):
                continue
            n = min(r["n_runs"] for r in pts)
            x = [r["share_pct"] for r in pts]
            ax_sf.plot(x, [r["split_failures_per_hour"] for r in pts], "o-", color=f"C{k}",
                       label=f"{label} (n ≥ {n} runs)")  # fmt: skip
            ax_aog.plot(x, [100.0 * (r["percent_aog"] or 0.0) for r in pts], "o-",
                        color=f"C{k}")  # fmt: skip
        ax_sf.set_title(f"{device}, phase {phase}: split failures per hour")
        ax_aog.set_title(f"{device}, phase {phase}: arrivals on green (%)")
        ax_sf.set_ylabel("split failures / h")
        ax_aog.set_ylabel("arrivals on green (%)")
        for ax in (ax_sf, ax_aog):
            ax.grid(alpha=0.3)
        ax_sf.legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("equipped share (%)")
    return _save(fig, out_dir, "signal_performance")


# --- registry ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class FigureSpec:
    name: str
    paper_label: str
    caption: str
    draw: Callable[[duckdb.DuckDBPyConnection, Path], Path]
    study: str = "table3"  # the study whose batches the figure reads


FIGURES: dict[str, FigureSpec] = {
    spec.name: spec
    for spec in (
        FigureSpec(
            "trajectories-free",
            "fig-trajectories-free",
            "Free road: trajectories, speeds and accelerations of the first ten vehicles.",
            lambda con, out: trajectories(con, out, "free_road"),
        ),
        FigureSpec(
            "trajectories-red",
            "fig-trajectories-stop",
            "Red light ahead: trajectories, speeds and accelerations of the first ten vehicles.",
            lambda con, out: trajectories(con, out, "red_light"),
        ),
        FigureSpec(
            "detector-free",
            "fig-model-comparison-free",
            "Free road: flow, gap, speed and acceleration at the detector per crossing.",
            lambda con, out: detector_points(con, out, "free_road"),
        ),
        FigureSpec(
            "detector-red",
            "fig-model-comparison-stop",
            "Red light ahead: flow, gap, speed and acceleration at the detector.",
            lambda con, out: detector_points(con, out, "red_light"),
        ),
        FigureSpec(
            "amax",
            "fig-acceleration-comparison",
            "Flow at the detector for a_max 0.8, 1.5 and 2.5 m/s².",
            amax_comparison,
        ),
        FigureSpec(
            "acc-portion-free",
            "fig-acc-portion-free",
            "Free road: point measurements at 0, 50 and 100 % ACC / CACC (IIDM).",
            lambda con, out: acc_portion_points(con, out, "free_road"),
            study="penetration",
        ),
        FigureSpec(
            "acc-portion-red",
            "fig-acc-portion-stop",
            "Red light ahead: point measurements at 0, 50 and 100 % ACC / CACC (IIDM).",
            lambda con, out: acc_portion_points(con, out, "red_light"),
            study="penetration",
        ),
        FigureSpec(
            "throughput-share",
            "fig-acc-cacc-per-model",
            "Throughput against ACC / CACC share with the equilibrium curve.",
            throughput_share,
            study="penetration",
        ),
        FigureSpec(
            "macro-contours",
            "fig-macro-contours",
            "IIDM macro model, red light: flow and speed contours for three a_max.",
            macro_contours,
            study="macro",
        ),
        FigureSpec(
            "queues",
            "fig-queues",
            "SUMO: queue dynamics at the bottleneck approach.",
            queue_dynamics,
            study="arterial",
        ),
        FigureSpec(
            "travel-times",
            "tab-travel-times",
            "SUMO: mean travel time by route, vehicle class and share.",
            travel_times,
            study="arterial",
        ),
        FigureSpec(
            "paired-differences",
            "tab-travel-times",
            "SUMO: same-seed differences of mean travel time with 95 % intervals (paired t "
            "bars, bootstrap ticks): the evidence behind the verdicts.",
            paired_differences,
            study="arterial",
        ),
        FigureSpec(
            "signal-performance",
            "atspm-signal-performance",
            "SUMO in practitioners' terms: split failures per hour and arrivals on green "
            "against the equipped share at the signal phases with the most split failures.",
            signal_performance,
            study="arterial",
        ),
    )
}


def figure_names() -> list[str]:
    return list(FIGURES)


@dataclass(frozen=True)
class PlotResult:
    paths: list[Path]
    skipped: list[tuple[str, str]]  # (figure, why), one line each


def plot(
    data_dir: Path,
    name: str,
    out_dir: Path | str,
    *,
    where: str | None = None,
    studies: dict[str, str] | None = None,
    catalog: Callable[..., duckdb.DuckDBPyConnection] | None = None,
    progress: Callable[[str], None] | None = None,
) -> PlotResult:
    """``acclab plot NAME --out DIR``: one figure, or ``all``.

    Each figure reads its study (``FigureSpec.study``), optionally narrowed by ``where``;
    ``studies`` maps a study name to the id of a variant to read instead (``{"penetration":
    "penetration-1a2b3c4d"}``, a study run with other parameters).
    For ``all`` a figure whose study is missing or whose data is incomplete is skipped with
    one line saying why and which command produces it; a single named figure raises."""
    from pipeline.sql.catalog import open_catalog

    opener = catalog or open_catalog
    if name != "all" and name not in FIGURES:
        raise FigureDataError(f"unknown figure {name!r} (known: all, {', '.join(FIGURES)})")
    specs = list(FIGURES.values()) if name == "all" else [FIGURES[name]]
    out = Path(out_dir)
    paths: list[Path] = []
    skipped: list[tuple[str, str]] = []
    connections: dict[str, duckdb.DuckDBPyConnection | AcclabError] = {}
    for spec in specs:
        study_id = (studies or {}).get(spec.study, spec.study)
        if study_id not in connections:
            try:
                connections[study_id] = opener(data_dir, study=study_id, where=where)
            except AcclabError as exc:
                connections[study_id] = exc
        con = connections[study_id]
        if progress:
            progress(spec.name)
        try:
            if isinstance(con, AcclabError):
                raise FigureDataError(str(con))
            paths.append(spec.draw(con, out))
        except FigureDataError as exc:
            if name != "all":
                raise
            skipped.append((spec.name, str(exc)))
    return PlotResult(paths, skipped)
