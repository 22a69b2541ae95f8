"""``simulate(config) -> SimulationResult``: the micro model as Arrow tables.

Pure: no files, no printing, no metrics. Same config (seed included), same tables.
Rows are ordered run, then vehicle, then time (steps) and run, then time (events).
Recorded step values (x, v, a, gap) are rounded to ``config.record_quantum`` (2^-20, about
1e-6 in SI units, by default): far below the model's resolution, and it shrinks the
steps log on disk about fourfold. Detector events are never rounded.
The head's leader in the red-light experiment is the blocking vehicle, not a vehicle of
the run: its ``leader_id`` is null while its ``gap`` is the distance to it.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from eventlog.identity import run_id_for
from eventlog.schema import (
    SIM_RUNS_SCHEMA,
    VTYPES,
    SimulationResult,
    events_schema,
    steps_schema,
)
from simulators.micro import models, placement
from simulators.micro.config import MicroConfig
from simulators.micro.engine import Crossings, Trace, run_batch

STEPS_SCHEMA = steps_schema()
EVENTS_SCHEMA = events_schema()


def detector_name(position_m: float) -> str:
    """Detector ids: ``x0`` for the first signal, ``x150`` for 150 m downstream."""
    return f"x{position_m:g}"


def simulate(config: MicroConfig) -> SimulationResult:
    queue_patterns = placement.patterns(config)
    crossings, trace = run_batch(config, queue_patterns)
    digest = config.identity_digest()
    run_ids = [run_id_for("micro", digest, r) for r in range(config.replicates)]
    return SimulationResult(
        runs=_runs_table(config, run_ids, queue_patterns),
        steps=_steps_table(config, run_ids, queue_patterns, trace),
        events=_events_table(config, run_ids, queue_patterns, crossings),
    )


def _runs_table(config: MicroConfig, run_ids: list[str], queue_patterns: list[str]) -> pa.Table:
    config_json = config.canonical_json()
    rows = []
    for r, (run_id, pattern) in enumerate(zip(run_ids, queue_patterns, strict=True)):
        kind, share = placement.summarize(pattern)
        rows.append(
            {
                "run_id": run_id,
                "simulator": "micro",
                "scenario": "queue",
                "experiment": config.experiment,
                "model": config.model,
                "a_max": config.a_max_mps2,
                # the configured kind and share, so that a 10 % case stays a 10 % case
                # even when a random ordering happens to hold no equipped vehicle
                "kind": kind if config.placement == "pattern" else config.kind,
                "share": share if config.placement == "pattern" else config.share,
                "placement": config.placement,
                "pattern": pattern,
                "seed": config.seed,
                "replicate": r,
                "dt_s": config.dt_s,
                "duration_s": config.duration_s,
                "count_window_start_s": config.count_window_start_s,
                "count_window_s": config.count_window_s,
                "config_json": config_json,
            }
        )
    return pa.Table.from_pylist(rows, schema=SIM_RUNS_SCHEMA)


def _vtype_codes(queue_patterns: list[str]) -> np.ndarray:
    codes = np.array([[ord(c) for c in p] for p in queue_patterns], dtype=np.int16)
    return np.where(codes == ord("A"), 1, np.where(codes == ord("C"), 2, 0)).astype(np.int8)


def _dict(
    indices: np.ndarray, values: list[str] | tuple[str, ...], index_type: pa.DataType = pa.int8()
) -> pa.DictionaryArray:
    return pa.DictionaryArray.from_arrays(pa.array(indices, index_type), pa.array(values))


def quantize(values: np.ndarray, quantum: float | None) -> np.ndarray:
    """Round to the nearest multiple of ``quantum`` (a power of two), NaN kept.

    Adding and removing 1.5 * 2^52 * quantum rounds exactly in float64 for |value| below
    2^51 * quantum (2.1e9 m for 2^-20): the low mantissa bits become zeros, which is what
    lets Parquet compress trajectories to a few bytes per value.
    """
    if quantum is None:
        return values
    magic = 1.5 * 2.0**52 * quantum
    return (values + magic) - magic


def _steps_table(
    config: MicroConfig, run_ids: list[str], queue_patterns: list[str], trace: Trace
) -> pa.Table:
    n_batch, n_veh, n_rec = trace.x.shape
    if n_rec == 0:
        return STEPS_SCHEMA.empty_table()
    n = n_rec * n_batch * n_veh
    q = config.record_quantum

    # (B, N, rec): rows ordered by run, then vehicle, then time
    run_index = np.repeat(np.arange(n_batch, dtype=np.int32), n_veh * n_rec)
    veh_id = np.tile(np.repeat(np.arange(n_veh, dtype=np.int32), n_rec), n_batch)
    leader = veh_id - 1
    gap = quantize(trace.gap.reshape(-1), q)
    columns = {
        "run_id": pa.DictionaryArray.from_arrays(pa.array(run_index), pa.array(run_ids)),
        "t": pa.array(np.tile(trace.t, n_batch * n_veh)),
        "veh_id": pa.array(veh_id),
        "vtype": _dict(np.repeat(_vtype_codes(queue_patterns).reshape(-1), n_rec), VTYPES),
        "edge": _dict(np.zeros(n, np.int32), ["main"], pa.int32()),
        "lane": _dict(np.zeros(n, np.int32), ["main"], pa.int32()),
        "x": pa.array(quantize(trace.x.reshape(-1), q)),
        "odometer_m": pa.nulls(n, pa.float64()),
        "v": pa.array(quantize(trace.v.reshape(-1), q)),
        "a": pa.array(quantize(trace.a.reshape(-1), q)),
        "gap": pa.array(gap, mask=np.isnan(gap)),
        "leader_id": pa.array(leader, mask=leader < 0),
        "cf_mode": _dict(trace.mode.reshape(-1), models.MODE_NAMES),
        "platoon_id": pa.nulls(n, pa.int32()),
        "platoon_role": pa.nulls(n, STEPS_SCHEMA.field("platoon_role").type),
    }
    return pa.table(columns, schema=STEPS_SCHEMA)


def _events_table(
    config: MicroConfig, run_ids: list[str], queue_patterns: list[str], crossings: Crossings
) -> pa.Table:
    vtypes = _vtype_codes(queue_patterns)
    order = np.lexsort((crossings.vehicle, crossings.detector, crossings.t, crossings.replicate))
    rep = crossings.replicate[order]
    veh = crossings.vehicle[order]
    names = [detector_name(d) for d in config.detectors_m]
    gap = crossings.gap[order]
    detector_rows = pa.table(
        {
            "run_id": pa.array([run_ids[r] for r in rep], pa.string()),
            "t": pa.array(crossings.t[order], pa.float64()),
            "kind": pa.array(["detector"] * len(order), pa.string()),
            "source": pa.array([names[j] for j in crossings.detector[order]], pa.string()),
            "veh_id": pa.array(veh, pa.int32()),
            "vtype": pa.array([VTYPES[c] for c in vtypes[rep, veh]], pa.string()),
            "v": pa.array(crossings.v[order], pa.float64()),
            "gap": pa.array(gap, pa.float64(), mask=np.isnan(gap)),
            "detail": pa.nulls(len(order), pa.string()),
        },
        schema=EVENTS_SCHEMA,
    )
    # the signal states at green (t = 0): first signal green, second signal red
    signal_rows = []
    for run_id in run_ids:
        signal_rows.append(_signal(run_id, "signal_1", "green"))
        if config.experiment == "red_light":
            signal_rows.append(_signal(run_id, "signal_2", "red"))
    signals = pa.Table.from_pylist(signal_rows, schema=EVENTS_SCHEMA)
    # one table per run: its signal events (t = 0) before its crossings
    parts = []
    starts = np.searchsorted(rep, np.arange(len(run_ids) + 1))
    per_run_signals = 2 if config.experiment == "red_light" else 1
    for r in range(len(run_ids)):
        parts.append(signals.slice(r * per_run_signals, per_run_signals))
        parts.append(detector_rows.slice(starts[r], starts[r + 1] - starts[r]))
    return pa.concat_tables(parts) if parts else EVENTS_SCHEMA.empty_table()


def _signal(run_id: str, source: str, state: str) -> dict[str, object]:
    return {
        "run_id": run_id,
        "t": 0.0,
        "kind": "signal",
        "source": source,
        "veh_id": None,
        "vtype": None,
        "v": None,
        "gap": None,
        "detail": state,
    }
