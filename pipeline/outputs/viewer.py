"""Offline rerun recordings (.rrd) of stored runs: ``acclab view RUN_ID [RUN_ID] --out f.rrd``.

Reads the catalog only (a DuckDB connection with the views ``runs``, ``steps``,
``events``, ``links``), never a simulator. Entity paths and layout: see
:mod:`pipeline.outputs.blueprint`.

Choices:
- Bulk data goes through ``send_columns`` with a ``sim_time`` duration timeline (seconds of
  simulated time, as stored in ``t``); one call per entity, never one ``log`` per row.
  Constants (trajectory strips, the lane shapes, the macro fields, styles) are static.
- Two runs are logged into one recording under their own ``/run/{id}`` roots and shown
  side by side on the same ``sim_time`` timeline. With ``align_start=True`` each run's time
  is shifted so that its first step is 0 (useful for SUMO runs that begin later).
- SUMO steps give ``odometer_m`` (distance driven since insertion; SUMO's ``x`` is null),
  taken as measured from the start of the route's first edge. The position on the current
  lane is recovered per (vehicle, edge) visit: on the first edge it is ``odometer_m``
  itself, on every later edge ``odometer_m`` minus its value at the first step on that
  edge. The error is at most one step of travel; it only places points for display. If
  the SUMO steps gain a lane-position column, use it instead.
- Micro and macro colours: ordinary blue, ACC green, CACC orange. SUMO: ordinary blue,
  standalone [C]ACC green, platoon leader cyan, follower white (the paper's screenshot).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import subprocess
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import duckdb
import numpy as np
import pyarrow as pa
import rerun as rr

from pipeline.errors import AcclabError
from pipeline.outputs import blueprint
from pipeline.outputs import files as outputs
from pipeline.sql.loader import run_query

VTYPE_RGB: dict[str, tuple[int, int, int]] = {
    "ordinary": (40, 110, 255),
    "acc": (0, 190, 60),
    "cacc": (255, 140, 0),
}
SUMO_ROLE_RGB: dict[str, tuple[int, int, int]] = {
    "ordinary": (40, 110, 255),
    "standalone": (0, 200, 0),
    "leader": (0, 255, 255),
    "follower": (255, 255, 255),
}
LANE_RGB = (128, 128, 128)
UNKNOWN_RGB = (200, 0, 200)
TIMELINE = "sim_time"


class ViewerDataError(AcclabError, ValueError):
    """The runs asked for are not in the catalog, or have nothing to show."""


@dataclass(frozen=True)
class Recording:
    """What :func:`record_runs` wrote."""

    path: Path
    run_ids: tuple[str, ...]
    spawned: bool


def _np(tbl: pa.Table, col: str) -> np.ndarray:
    return tbl.column(col).to_numpy(zero_copy_only=False)


def _runs_rows(con: duckdb.DuckDBPyConnection, run_ids: Sequence[str]) -> dict[str, dict[str, Any]]:
    tbl = run_query(con, "viewer_runs", variables={"run_ids": list(run_ids)})
    rows = {r["run_id"]: r for r in tbl.to_pylist()}
    missing = [r for r in run_ids if r not in rows]
    if missing:
        raise ViewerDataError(f"runs not in the catalog: {', '.join(missing)} (see `acclab runs`)")
    return rows


def _info_markdown(row: dict[str, Any]) -> str:
    lines = [f"# run {row['run_id']}", ""]
    for key, value in row.items():
        if key == "config_json" or value is None:
            continue
        lines.append(f"- **{key}**: {value}")
    lines += ["", "```json", str(row.get("config_json", "")), "```"]
    return "\n".join(lines)


def _groups(keys: np.ndarray) -> list[tuple[Any, int, int]]:
    """(key, start, stop) of each run of equal consecutive keys (input sorted by key)."""
    if len(keys) == 0:
        return []
    change = np.flatnonzero(keys[1:] != keys[:-1]) + 1
    starts = np.r_[0, change]
    stops = np.r_[change, len(keys)]
    return [(keys[s], int(s), int(e)) for s, e in zip(starts, stops, strict=True)]


def _time(t_s: np.ndarray, t0_s: float) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, duration=np.asarray(t_s, dtype=np.float64) - t0_s)


def signal_positions_m(row: dict[str, Any]) -> list[float]:
    """Stop lines of a micro run: x = 0, and the red light's ``signal_distance_m`` if any."""
    out = [0.0]
    if row.get("experiment") == "red_light":
        with contextlib.suppress(KeyError, TypeError, ValueError):
            out.append(float(json.loads(row.get("config_json") or "{}")["signal_distance_m"]))
    return out


def log_micro_run(
    rec: rr.RecordingStream,
    con: duckdb.DuckDBPyConnection,
    run_id: str,
    t0_s: float = 0.0,
    signals_m: Sequence[float] = (0.0,),
) -> Any:
    """Log one micro run (trajectories, v, a per vehicle, detector crossings); return its view."""
    root = blueprint.run_root(run_id)
    steps = run_query(con, "viewer_micro_steps", variables={"run_id": run_id})
    if steps.num_rows == 0:
        raise ViewerDataError(f"run {run_id} has no steps in the catalog")
    veh = _np(steps, "veh_id")
    t_s, x_m = _np(steps, "t"), _np(steps, "x")
    v_ms, a_ms2 = _np(steps, "v"), _np(steps, "a")
    vtype = np.asarray(steps.column("vtype").to_pylist(), dtype=object)

    rec.log(f"{root}/time_space", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    veh_ids = []
    for veh_id, s, e in _groups(veh):
        veh_ids.append(veh_id)
        path = f"{root}/veh/{veh_id}"
        rgb = VTYPE_RGB.get(str(vtype[s]), UNKNOWN_RGB)
        name = f"veh {veh_id} ({vtype[s]})"
        rec.log(
            f"{root}/time_space/veh/{veh_id}",
            rr.LineStrips2D([np.c_[t_s[s:e] - t0_s, x_m[s:e]]], colors=[rgb], labels=[name]),
            static=True,
        )
        for comp, values in (("x", x_m), ("v", v_ms), ("a", a_ms2)):
            rec.log(f"{path}/{comp}", rr.SeriesLines(colors=[rgb], names=[name]), static=True)
            rec.send_columns(
                f"{path}/{comp}",
                indexes=[_time(t_s[s:e], t0_s)],
                columns=rr.Scalars.columns(scalars=values[s:e]),
            )
    # every vehicle's current (t, x) at the time cursor: one row per step, all vehicles
    order = np.lexsort((veh, t_s))
    times, counts = np.unique(t_s[order], return_counts=True)
    rec.send_columns(
        f"{root}/time_space/now",
        indexes=[_time(times, t0_s)],
        columns=rr.Points2D.columns(
            positions=np.c_[t_s[order] - t0_s, x_m[order]],
            colors=np.array(
                [VTYPE_RGB.get(str(v), UNKNOWN_RGB) for v in vtype[order]], dtype=np.uint8
            ),
        ).partition(counts),
    )
    t_lo, t_hi = float(t_s.min() - t0_s), float(t_s.max() - t0_s)
    rec.log(
        f"{root}/time_space/signal",
        rr.LineStrips2D(
            [[[t_lo, x], [t_hi, x]] for x in signals_m],
            colors=[(255, 0, 0)],
            labels=[f"signal x={x:g}" for x in signals_m],
        ),
        static=True,
    )
    detectors = _log_detectors(rec, con, run_id, t0_s)
    return blueprint.micro_view(run_id, veh_ids, detectors)


def detector_position_m(source: str) -> float:
    """Where a detector sits: ``x0`` is the stop line (0 m), ``x120`` would be 120 m."""
    try:
        return float(source[1:]) if source.startswith("x") else 0.0
    except ValueError:
        return 0.0


def _log_detectors(
    rec: rr.RecordingStream, con: duckdb.DuckDBPyConnection, run_id: str, t0_s: float
) -> list[str]:
    root = blueprint.run_root(run_id)
    ev = run_query(con, "viewer_detectors", variables={"run_id": run_id})
    sources = np.asarray(ev.column("source").to_pylist(), dtype=object)
    t_s = _np(ev, "t")
    v_ms = np.asarray(ev.column("v").to_pylist(), dtype=np.float64)  # null -> nan
    gap = np.asarray(ev.column("gap").to_pylist(), dtype=np.float64)
    vtypes = ev.column("vtype").to_pylist()
    vehs = ev.column("veh_id").to_pylist()
    out = []
    for source, s, e in _groups(sources):
        out.append(str(source))
        x_det = detector_position_m(str(source))
        colors = [VTYPE_RGB.get(str(vt), UNKNOWN_RGB) for vt in vtypes[s:e]]
        rec.log(
            f"{root}/time_space/detector/{source}",
            rr.Points2D(
                np.c_[t_s[s:e] - t0_s, np.full(e - s, x_det)],
                colors=colors,
                radii=0.5,
                labels=[f"veh {v}" for v in vehs[s:e]],
            ),
            static=True,
        )
        for comp, values, rgb in (("v", v_ms, (255, 60, 60)), ("gap", gap, (200, 200, 0))):
            keep = ~np.isnan(values[s:e])
            rec.log(
                f"{root}/detector/{source}/{comp}",
                rr.SeriesPoints(colors=[rgb], names=[f"{source} {comp}"], markers=["circle"]),
                static=True,
            )
            if keep.any():
                rec.send_columns(
                    f"{root}/detector/{source}/{comp}",
                    indexes=[_time(t_s[s:e][keep], t0_s)],
                    columns=rr.Scalars.columns(scalars=values[s:e][keep]),
                )
    return out


def _colormap_rgb(field: np.ndarray) -> np.ndarray:
    """Viridis colours of a 2D field, NaN-safe, as uint8 RGB."""
    from matplotlib import colormaps

    lo, hi = np.nanmin(field), np.nanmax(field)
    scaled = np.zeros_like(field) if hi <= lo else (field - lo) / (hi - lo)
    rgba = colormaps["viridis"](np.nan_to_num(scaled))
    return (rgba[..., :3] * 255).astype(np.uint8)


def macro_fields(
    con: duckdb.DuckDBPyConnection, run_id: str
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """(t_s, x_m, {rho, V, f}) of a macro run, each field shaped (n_links, n_times)."""
    links = run_query(con, "viewer_links", variables={"run_id": run_id})
    if links.num_rows == 0:
        raise ViewerDataError(f"run {run_id} has no links rows in the catalog")
    t_all, link = _np(links, "t"), _np(links, "link")
    t_s, t_idx = np.unique(t_all, return_inverse=True)
    link_ids, l_idx = np.unique(link, return_inverse=True)
    x_m = np.zeros(len(link_ids))
    x_m[l_idx] = _np(links, "x")
    fields = {}
    for q in ("rho", "V", "f"):
        arr = np.full((len(link_ids), len(t_s)), np.nan)
        arr[l_idx, t_idx] = _np(links, q)
        fields[q] = arr
    return t_s, x_m, fields


def log_macro_run(
    rec: rr.RecordingStream, con: duckdb.DuckDBPyConnection, run_id: str, t0_s: float = 0.0
) -> Any:
    """Log one macro run: rho, V, f over (x, t) as static tensors and colour-mapped images.

    ``t0_s`` is accepted for symmetry with the other loggers; the fields are static.
    """
    root = blueprint.run_root(run_id)
    _t_s, _x_m, fields = macro_fields(con, run_id)
    for q, arr in fields.items():
        rec.log(f"{root}/macro/{q}", rr.Tensor(arr, dim_names=["x", "t"]), static=True)
        # image rows run top-down: flip so that space grows upwards, time to the right
        rec.log(f"{root}/macro/{q}/image", rr.Image(_colormap_rgb(arr[::-1, :])), static=True)
    return blueprint.macro_view(run_id)


SUMO_CACHE_DIR = Path("~/.cache/acclab/sumo")
_EDGE_ID = re.compile(r'<edge id="([^"]+)"')


def _net_edges(path: Path) -> set[str]:
    return set(_EDGE_ID.findall(path.read_text(encoding="utf-8", errors="replace")))


def net_file_for_run(
    config_json: str,
    base_dirs: Sequence[Path] = (),
    edges: set[str] | None = None,
    cache_dir: Path = SUMO_CACHE_DIR,
) -> Path:
    """The SUMO network of a run, found from its config without importing the simulator.

    Candidates, in order: a ``net_file`` or ``scenario_dir`` key at any depth of the JSON; a
    ``scenario`` that is a directory (its ``*.net.xml``); the generated arterial networks in
    ``cache_dir`` (newest first). Relative paths are tried against ``base_dirs`` and the
    current directory. With ``edges`` (the run's edges), the first candidate holding all of
    them wins; otherwise the first that exists. A caller may pass another lookup to
    :func:`record_runs` (``net_file_lookup``).
    """

    def find(obj: Any, key: str) -> Any:
        if isinstance(obj, dict):
            if obj.get(key):
                return obj[key]
            children = list(obj.values())
        elif isinstance(obj, list):
            children = obj
        else:
            return None
        for v in children:
            hit = find(v, key)
            if hit is not None:
                return hit
        return None

    cfg = json.loads(config_json)
    candidates: list[Path] = []
    for base in [*base_dirs, Path.cwd()]:
        net = find(cfg, "net_file")
        if net is not None:
            candidates.append(Path(base) / str(net))
        for key in ("scenario_dir", "scenario"):
            scen = find(cfg, key)
            if isinstance(scen, str) and (Path(base) / scen).is_dir():
                candidates += sorted((Path(base) / scen).glob("*.net.xml"))
    cache = Path(cache_dir).expanduser()
    if cache.is_dir():
        candidates += sorted(cache.glob("*.net.xml"), key=lambda p: -p.stat().st_mtime)
    for cand in candidates:
        if cand.is_file() and (edges is None or edges <= _net_edges(cand)):
            return cand
    raise ViewerDataError(
        "no SUMO network found for the run (config keys net_file / scenario_dir / scenario, "
        f"or {cache_dir}/*.net.xml holding its edges)"
    )


def lane_positions_m(
    veh: np.ndarray, edge: np.ndarray, x_m: np.ndarray, lane_length_m: np.ndarray
) -> np.ndarray:
    """Position on the current lane from the position along the route (module docstring).

    Rows must be sorted by (veh, t).
    """
    pos = np.empty_like(x_m)
    first_edge_of_veh = True
    prev_veh = None
    key = np.array([f"{v}\x00{e}" for v, e in zip(veh, edge, strict=True)], dtype=object)
    for _, s, e in _groups(key):
        if veh[s] != prev_veh:
            first_edge_of_veh, prev_veh = True, veh[s]
        if first_edge_of_veh:
            pos[s:e] = x_m[s:e]
        else:
            pos[s:e] = x_m[s:e] - x_m[s]
        first_edge_of_veh = False
    return np.clip(pos, 0.0, lane_length_m)


def sumo_color(vtype: str | None, role: str | None) -> tuple[int, int, int]:
    """Ordinary blue; equipped by platoon role (standalone green, leader cyan, follower white)."""
    if vtype in (None, "ordinary"):
        return SUMO_ROLE_RGB["ordinary"]
    return SUMO_ROLE_RGB.get(role or "standalone", SUMO_ROLE_RGB["standalone"])


def log_sumo_run(
    rec: rr.RecordingStream,
    con: duckdb.DuckDBPyConnection,
    run_id: str,
    t0_s: float = 0.0,
    *,
    config_json: str,
    sample_s: float = 1.0,
    net_file: Path | None = None,
) -> Any:
    """Log one SUMO run: lane shapes (static) and vehicles as points every ``sample_s``."""
    import sumolib

    root = blueprint.run_root(run_id)
    steps = run_query(con, "viewer_sumo_steps", variables={"run_id": run_id})
    if steps.num_rows == 0:
        raise ViewerDataError(f"run {run_id} has no steps in the catalog")
    edge = np.asarray(steps.column("edge").to_pylist(), dtype=object)
    if net_file is None:
        run_edges = {str(e) for e in np.unique(edge.astype(str)) if not str(e).startswith(":")}
        net_file = net_file_for_run(config_json, edges=run_edges)
    net = sumolib.net.readNet(str(net_file), withInternal=True)
    lanes = {lane.getID(): lane for e in net.getEdges(withInternal=True) for lane in e.getLanes()}
    rec.log(f"{root}/map", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    rec.log(
        f"{root}/map/lanes",
        rr.LineStrips2D([ln.getShape() for ln in lanes.values()], colors=[LANE_RGB], radii=0.4),
        static=True,
    )
    veh = np.asarray(steps.column("veh_id").to_pylist(), dtype=object)
    lane = np.asarray(steps.column("lane").to_pylist(), dtype=object)
    t_s, x_m = _np(steps, "t"), _np(steps, "odometer_m")
    lane_len = np.array([lanes[ln].getLength() if ln in lanes else np.inf for ln in lane])
    pos = lane_positions_m(veh, edge, x_m, lane_len)
    # keep one row every sample_s of simulated time
    tick = np.round((t_s - t_s.min()) / sample_s, 6)
    keep = np.isclose(tick, np.round(tick)) & np.isfinite(lane_len)
    xy = np.full((len(t_s), 2), np.nan)
    for ln in np.unique(lane[keep]):
        rows = np.flatnonzero(keep & (lane == ln))
        shape = np.asarray(lanes[ln].getShape(), dtype=np.float64)
        seg = np.r_[0.0, np.cumsum(np.hypot(*np.diff(shape, axis=0).T))]
        offset = pos[rows] * (seg[-1] / max(lanes[ln].getLength(), 1e-9))
        xy[rows, 0] = np.interp(offset, seg, shape[:, 0])
        xy[rows, 1] = np.interp(offset, seg, shape[:, 1])
    vtype = steps.column("vtype").to_pylist()
    role = steps.column("platoon_role").to_pylist()
    idx = np.flatnonzero(keep)
    idx = idx[np.lexsort((veh[idx].astype(str), t_s[idx]))]
    times, counts = np.unique(t_s[idx], return_counts=True)
    colors = np.array([sumo_color(vtype[i], role[i]) for i in idx], dtype=np.uint8)
    rec.send_columns(
        f"{root}/map/vehicles",
        indexes=[_time(times, t0_s)],
        columns=rr.Points2D.columns(
            positions=xy[idx], colors=colors, labels=[str(v) for v in veh[idx]]
        ).partition(counts),
    )
    return blueprint.sumo_view(run_id)


def viewer_available() -> bool:
    """True when a rerun viewer binary and a display are present."""
    has_display = os.name == "nt" or bool(
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )
    return has_display and shutil.which("rerun") is not None


def spawn_viewer(path: Path) -> bool:
    """Open the recording in the rerun viewer if one is available; return whether it was."""
    if not viewer_available():
        return False
    subprocess.Popen(["rerun", str(path)], start_new_session=True)
    return True


def record_runs(
    con: duckdb.DuckDBPyConnection,
    run_ids: Sequence[str],
    out_path: Path | str,
    *,
    spawn: bool = False,
    align_start: bool = False,
    sumo_sample_s: float = 1.0,
    net_file_lookup: Callable[[str], Path] | None = None,
) -> Recording:
    """Write one offline .rrd of one or more runs, side by side and time-aligned.

    Raises :class:`ViewerDataError` when a run is not in the catalog or has no data.
    """
    if not run_ids:
        raise ViewerDataError("give at least one run id (see `acclab runs`)")
    rows = _runs_rows(con, run_ids)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    outputs.check_target(out, "recording")  # before any work: a directory, a device, ...
    strict = rr.strict_mode()
    rr.set_strict_mode(True)  # a malformed column raises instead of being dropped with a warning
    try:
        return _record(con, run_ids, rows, out, spawn, align_start, sumo_sample_s, net_file_lookup)
    finally:
        rr.set_strict_mode(strict)


def _record(
    con: duckdb.DuckDBPyConnection,
    run_ids: Sequence[str],
    rows: dict[str, dict[str, Any]],
    out: Path,
    spawn: bool,
    align_start: bool,
    sumo_sample_s: float,
    net_file_lookup: Callable[[str], Path] | None,
) -> Recording:
    rec = rr.RecordingStream("acclab", recording_id="-".join(run_ids))
    with outputs.atomic_target(out, "recording") as tmp:  # removed on failure
        rec.save(str(tmp))
        try:
            columns = _log_runs(
                rec, con, run_ids, rows, align_start, sumo_sample_s, net_file_lookup
            )
            rec.send_blueprint(blueprint.side_by_side(columns))
        finally:
            rec.flush()
            rec.disconnect()
    spawned = spawn_viewer(out) if spawn else False
    return Recording(path=out, run_ids=tuple(run_ids), spawned=spawned)


def _log_runs(
    rec: rr.RecordingStream,
    con: duckdb.DuckDBPyConnection,
    run_ids: Sequence[str],
    rows: dict[str, dict[str, Any]],
    align_start: bool,
    sumo_sample_s: float,
    net_file_lookup: Callable[[str], Path] | None,
) -> list[Any]:
    """Log every run into ``rec``; return the blueprint column of each."""
    columns = []
    for run_id in run_ids:
        row = rows[run_id]
        sim = str(row["simulator"])
        t0_s = 0.0
        if align_start:
            first = run_query(con, "viewer_first_t", variables={"run_id": run_id, "simulator": sim})
            t0_s = float(first.column("t0_s")[0].as_py() or 0.0)
        rec.log(
            f"{blueprint.run_root(run_id)}/info",
            rr.TextDocument(_info_markdown(row), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        if sim == "micro":
            columns.append(log_micro_run(rec, con, run_id, t0_s, signal_positions_m(row)))
        elif sim == "macro":
            columns.append(log_macro_run(rec, con, run_id, t0_s))
        elif sim == "sumo":
            net = net_file_lookup(row["config_json"]) if net_file_lookup else None
            columns.append(
                log_sumo_run(
                    rec,
                    con,
                    run_id,
                    t0_s,
                    config_json=row["config_json"],
                    sample_s=sumo_sample_s,
                    net_file=net,
                )
            )
        else:
            raise ViewerDataError(f"run {run_id}: unknown simulator {sim!r}")
    return columns
