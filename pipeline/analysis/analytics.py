"""Traffic-engineering analytics of the event log: discharge, fundamental diagram, safety.

Every number comes from one SQL file of ``queries/final/`` run over the catalog views
(``runs``, ``steps``, ``events``, ``links``); this module only loads the files, sets their
tunables (DuckDB ``SET VARIABLE``) and returns Arrow tables. Python never recomputes a
metric. The conventions (position 1 timed from green, HCM saturation from position 5, lost
time over positions 1-4, the counting window, Edie's cells, TTC with a fixed obstacle, ...)
are written in each file's header and in ``docs/analytics.md``.

The CLI calls:

- ``acclab analyze discharge``  -> :func:`discharge` (tables ``saturation``, ``discharge``,
  ``discharge_pairs``; ``discharge_headways`` too with ``include_headways=True``)
- ``acclab analyze fundamental`` -> :func:`fundamental`
- ``acclab analyze safety``     -> :func:`safety` (tables ``safety``, ``braking``;
  ``safety_vehicles`` with ``include_vehicles=True``)
- ``acclab compare``            -> :func:`pipeline.analysis.compare.compare_runs`
- recording a run's config      -> :func:`pipeline.run.runner.step_length_warning`
"""

from __future__ import annotations

import re
from collections.abc import Mapping

import duckdb
import pyarrow as pa

from pipeline.errors import AcclabError
from pipeline.sql.loader import VariableValue, load_queries, run_query, run_sql

# The metric files of each ``acclab analyze`` topic, in the order they are shown.
ANALYSES: dict[str, tuple[str, ...]] = {
    "discharge": ("saturation", "discharge", "discharge_pairs"),
    "fundamental": ("fundamental",),
    "safety": ("safety", "braking"),
}

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def metric_sql(name: str) -> str:
    """The text of a view or analysis file (one SELECT, header comment first); an unknown
    name is an error."""
    if not _NAME.match(name):
        raise AcclabError(f"not a metric name: {name!r}")
    return load_queries().get(name).text


def run_metric(
    con: duckdb.DuckDBPyConnection,
    name: str,
    variables: Mapping[str, VariableValue] | None = None,
) -> pa.Table:
    """Run one SQL file of ``queries/`` over the catalog with the given tunables (the one
    runner, :func:`pipeline.sql.loader.run_sql`: tunables restored afterwards)."""
    return run_sql(con, metric_sql(name), variables=variables)


def analyze(
    con: duckdb.DuckDBPyConnection,
    topic: str,
    variables: Mapping[str, VariableValue] | None = None,
) -> dict[str, pa.Table]:
    """Every table of one ``acclab analyze`` topic (see :data:`ANALYSES`), by metric name."""
    if topic not in ANALYSES:
        raise AcclabError(f"unknown analysis {topic!r}; choose from {sorted(ANALYSES)}")
    return {name: run_metric(con, name, variables) for name in ANALYSES[topic]}


def _discharge_variables(
    max_headway_s: float,
    saturation_from_position: int,
    lost_time_positions: int,
    main_signal: str,
) -> dict[str, VariableValue]:
    if not main_signal:
        raise AcclabError("main_signal must name a signal")
    if max_headway_s <= 0:
        raise AcclabError("max_headway_s must be positive")
    if saturation_from_position < 2 or lost_time_positions < 1:
        raise AcclabError("saturation_from_position must be >= 2, lost_time_positions >= 1")
    return {
        "discharge_max_headway_s": float(max_headway_s),
        "saturation_from_position": int(saturation_from_position),
        "lost_time_positions": int(lost_time_positions),
        "discharge_signal": main_signal,
    }


def discharge(
    con: duckdb.DuckDBPyConnection,
    *,
    max_headway_s: float = 10.0,
    saturation_from_position: int = 5,
    lost_time_positions: int = 4,
    main_signal: str = "signal_1",
    include_headways: bool = False,
) -> dict[str, pa.Table]:
    """Queue discharge at the stop-bar detectors (``acclab analyze discharge``).

    Returns ``saturation`` (per run and detector: saturation headway, saturation flow
    veh/h/lane, start-up lost time), ``discharge`` (per config, detector and queue position:
    mean headway across runs and cycles) and ``discharge_pairs`` (per config and detector:
    headways by vehicle type and type of the vehicle in front); with ``include_headways``
    also ``discharge_headways`` (one row per crossing). Defaults follow the HCM: saturation
    from position 5, lost time over positions 1-4; position 1 is timed from green. The queue
    has gone at the first headway over ``max_headway_s``. ``main_signal`` is the signal a
    detector follows when neither its SUMO lane letters nor a signal of its own name exist
    (the micro model's first signal is ``signal_1``).
    """
    variables = _discharge_variables(
        max_headway_s, saturation_from_position, lost_time_positions, main_signal
    )
    names = [*ANALYSES["discharge"], *(["discharge_headways"] if include_headways else [])]
    return {name: run_metric(con, name, variables) for name in names}


def fundamental(
    con: duckdb.DuckDBPyConnection,
    *,
    window_s: float = 10.0,
    window_m: float = 50.0,
    eq_points: int = 100,
    eq_v_max_m_per_s: float = 20.0,
    eq_length_m: float = 5.0,
) -> pa.Table:
    """Edie flow/density/speed cells of every run beside the equilibrium curves.

    (``acclab analyze fundamental``). ``source`` is the run's simulator (micro, sumo, macro)
    or ``equilibrium``; flows in veh/h, densities in veh/km.
    """
    if window_s <= 0 or window_m <= 0 or eq_points < 1:
        raise AcclabError("window_s and window_m must be positive, eq_points >= 1")
    variables: dict[str, VariableValue] = {
        "fd_window_s": float(window_s),
        "fd_window_m": float(window_m),
        "eq_points": int(eq_points),
        "eq_v_max_m_per_s": float(eq_v_max_m_per_s),
        "eq_length_m": float(eq_length_m),
    }
    return run_metric(con, "fundamental", variables)


def safety(
    con: duckdb.DuckDBPyConnection,
    *,
    ttc_threshold_s: float = 1.5,
    time_gap_threshold_s: float = 1.0,
    braking_comfort_m_per_s2: float = 2.0,
    include_vehicles: bool = False,
) -> dict[str, pa.Table]:
    """Safety surrogates (``acclab analyze safety``).

    Returns ``safety`` (per run and vehicle type: minimum time gap and TTC, time shares
    below the thresholds, maximum deceleration and jerk) and ``braking`` (per simulator,
    experiment, model, a_max, kind and share: maximum deceleration and jerk, for the paper's
    claim about Helly); with ``include_vehicles`` also ``safety_vehicles`` (per vehicle).
    """
    if ttc_threshold_s <= 0 or time_gap_threshold_s <= 0 or braking_comfort_m_per_s2 <= 0:
        raise AcclabError("thresholds must be positive")
    variables: dict[str, VariableValue] = {
        "ttc_threshold_s": float(ttc_threshold_s),
        "time_gap_threshold_s": float(time_gap_threshold_s),
        "braking_comfort_m_per_s2": float(braking_comfort_m_per_s2),
    }
    names = [*ANALYSES["safety"], *(["safety_vehicles"] if include_vehicles else [])]
    return {name: run_metric(con, name, variables) for name in names}


# the axes along which a metric table's rows already differ (they are its columns)
TABLE_AXES = frozenset(
    {"seed", "share", "kind", "platoon_links", "model", "experiment", "a_max_mps2",
     "placement", "pattern", "replicates"}
)  # fmt: skip


def _flatten(config: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def configuration_note(con: duckdb.DuckDBPyConnection, table: pa.Table) -> str | None:
    """One line naming the config fields (beyond the table's own axes) in which the
    configurations behind a table's rows differ, or None when they differ in none. Rows of
    different configurations are never averaged (``case_id`` / ``context_id``); this says
    what tells them apart."""
    if not {"case_id", "context_id"} & set(table.column_names):
        return None
    import json

    configs = run_query(con, "case_configs").to_pylist()
    if len(configs) < 2:
        return None
    flat = [_flatten(json.loads(r["config"])) for r in configs]
    keys = sorted({k for f in flat for k in f} - TABLE_AXES)
    differing = []
    for key in keys:
        values = sorted({json.dumps(f.get(key), sort_keys=True) for f in flat})
        if len(values) > 1:
            shown = ", ".join(values[:4]) + (", ..." if len(values) > 4 else "")
            differing.append(f"{key} ({shown})")
    if not differing:
        return None
    return (
        f"the rows come from {len(configs)} configurations that also differ in: "
        + "; ".join(differing[:6])
        + (f"; and {len(differing) - 6} more fields" if len(differing) > 6 else "")
    )
