"""``simulate(config) -> SimulationResult``: the macroscopic model as Arrow tables.

Pure: no files, no printing, no metrics. Same config, same tables. The model is
deterministic: ``replicates`` repeat the same run under new run ids (``seed`` is only
recorded).

Tables:
- ``links``: one row per link per recorded step (every ``record_every`` steps, t = 0
  included), rows ordered run, t, link. ``link`` is the paper's 1-based index, ``x``
  the upstream end of the link in metres from the first signal (link i spans
  [x, x + dx); the first signal is the upstream end of ``signal_link``), ``f`` the flow
  out of the link (veh/s) computed from the state at t, i.e. the one used for the
  step t -> t + dt.
- ``events``: the signal states at t = 0 (``signal_1`` green; ``signal_2`` red in the
  red-light experiment), as the micro model logs them, then the detector events at the
  first signal: ``kind = 'detector'``, ``source = 'x0'``, one per vehicle, when the
  cumulative count N(t) across x = 0 reaches the vehicle's mark (``detector_convention``:
  N = veh_id for ``front``, N = veh_id + 1 for ``rear``). The flux is constant inside a
  step, so t is interpolated linearly inside it. ``veh_id`` is 0 for the head, as in the
  micro events; ``vtype`` is ``ordinary``; ``v`` is the speed of the link just upstream
  of x = 0 and ``gap`` = 1/rho - l there (null if that link is empty), both at the
  start of the step. So ``count(*) ... where kind = 'detector' and source = 'x0' and
  t < 60`` is the number of vehicles through the first signal in 60 s, as for micro.
- ``steps``: empty (there are no vehicles).
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from eventlog.identity import run_id_for
from eventlog.schema import (
    LINKS_SCHEMA,
    SIM_RUNS_SCHEMA,
    SimulationResult,
    events_schema,
    steps_schema,
)
from simulators.macro.config import MacroConfig
from simulators.macro.kernel import Trajectory, integrate

STEPS_SCHEMA = steps_schema()
EVENTS_SCHEMA = events_schema()
DETECTOR_SOURCE = "x0"


def simulate(config: MacroConfig) -> SimulationResult:
    """Run the macroscopic model once and lay it out as the event-log tables."""
    trajectory = integrate(config)
    digest = config.identity_digest()
    run_ids = [run_id_for("macro", digest, r) for r in range(config.replicates)]
    links = _links_table(config, trajectory)
    events = _events_table(config, trajectory)
    return SimulationResult(
        runs=_runs_table(config, run_ids),
        steps=STEPS_SCHEMA.empty_table(),
        events=_per_run(events, run_ids, EVENTS_SCHEMA),
        links=_per_run(links, run_ids, LINKS_SCHEMA),
    )


def detector_crossings(
    config: MacroConfig, trajectory: Trajectory
) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and step indices at which the cumulative count across x = 0 reaches
    each vehicle's mark, vehicle 0 (the head) first."""
    dt = config.dt_s
    n_after = np.cumsum(trajectory.det_f * dt)
    n_before = np.concatenate(([0.0], n_after[:-1]))
    offset = 0.0 if config.detector_convention == "front" else 1.0
    total = n_after[-1] if n_after.size else 0.0
    n_marks = int(np.ceil(total - offset)) if total > offset else 0
    marks = np.arange(n_marks, dtype=np.float64) + offset
    marks = marks[marks < total]
    step = np.searchsorted(n_after, marks, side="right")
    frac = (marks - n_before[step]) / (trajectory.det_f[step] * dt)
    t = (step + np.clip(frac, 0.0, 1.0)) * dt
    return t, step


def _runs_table(config: MacroConfig, run_ids: list[str]) -> pa.Table:
    config_json = config.canonical_json()
    rows = [
        {
            "run_id": run_id,
            "simulator": "macro",
            "scenario": "queue",
            "experiment": config.experiment,
            "model": config.model,
            "a_max": config.a_max_mps2,
            "kind": None,
            "share": 0.0,
            "placement": None,
            "pattern": None,
            "seed": config.seed,
            "replicate": r,
            "dt_s": config.dt_s,
            "duration_s": config.duration_s,
            "count_window_start_s": config.count_window_start_s,
            "count_window_s": config.count_window_s,
            "config_json": config_json,
        }
        for r, run_id in enumerate(run_ids)
    ]
    return pa.Table.from_pylist(rows, schema=SIM_RUNS_SCHEMA)


def _links_table(config: MacroConfig, trajectory: Trajectory) -> pa.Table:
    """The links rows of one run, with an empty run_id (filled in per run)."""
    n_rec, n = trajectory.rho_rec.shape
    link = np.tile(np.arange(1, n + 1, dtype=np.int32), n_rec)
    x = (link - config.signal_link).astype(np.float64) * config.dx_m
    return pa.table(
        {
            "run_id": pa.repeat(pa.scalar("", pa.string()), n_rec * n),
            "t": pa.array(np.repeat(trajectory.t_rec_s, n)),
            "link": pa.array(link),
            "x": pa.array(x),
            "rho": pa.array(trajectory.rho_rec.reshape(-1)),
            "V": pa.array(trajectory.v_rec.reshape(-1)),
            "f": pa.array(trajectory.f_rec.reshape(-1)),
        },
        schema=LINKS_SCHEMA,
    )


def _events_table(config: MacroConfig, trajectory: Trajectory) -> pa.Table:
    """The events of one run, with an empty run_id (filled in per run)."""
    signals = [("signal_1", "green")]
    if config.experiment == "red_light":
        signals.append(("signal_2", "red"))
    t, step = detector_crossings(config, trajectory)
    rho = trajectory.det_rho[step]
    gap = np.full(rho.shape, np.nan)
    np.divide(1.0, rho, out=gap, where=rho > 0)
    gap -= config.length_m
    n_sig, n_det = len(signals), t.size
    return pa.table(
        {
            "run_id": pa.array([""] * (n_sig + n_det), pa.string()),
            "t": pa.array(np.concatenate((np.zeros(n_sig), t))),
            "kind": pa.array(["signal"] * n_sig + ["detector"] * n_det, pa.string()),
            "source": pa.array([s for s, _ in signals] + [DETECTOR_SOURCE] * n_det),
            "veh_id": pa.array(
                np.concatenate((np.zeros(n_sig, np.int32), np.arange(n_det, dtype=np.int32))),
                mask=np.arange(n_sig + n_det) < n_sig,
            ),
            "vtype": pa.array([None] * n_sig + ["ordinary"] * n_det, pa.string()),
            "v": pa.array(
                np.concatenate((np.zeros(n_sig), trajectory.det_v[step])),
                mask=np.arange(n_sig + n_det) < n_sig,
            ),
            "gap": pa.array(
                np.concatenate((np.zeros(n_sig), gap)),
                mask=np.concatenate((np.ones(n_sig, bool), np.isnan(gap))),
            ),
            "detail": pa.array([d for _, d in signals] + [None] * n_det, pa.string()),
        },
        schema=EVENTS_SCHEMA,
    )


def _per_run(table: pa.Table, run_ids: list[str], schema: pa.Schema) -> pa.Table:
    """One copy of ``table`` per run id, run_id filled in, runs in order."""
    parts = []
    for run_id in run_ids:
        column = pa.repeat(pa.scalar(run_id, pa.string()), table.num_rows)
        parts.append(table.set_column(0, schema.field("run_id"), column))
    return pa.concat_tables(parts).cast(schema)
