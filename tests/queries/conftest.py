"""Builders of small constructed event logs for the metric SQL, and a query runner.

Each test registers Arrow tables in the event-log schemas into a fresh DuckDB connection
under the catalog's view names (runs, steps, events, links), so the SQL under test sees
exactly what the catalog would show.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable, Sequence
from typing import Any

import duckdb
import pyarrow as pa
import pytest

from eventlog.schema import LINKS_SCHEMA, RUNS_SCHEMA, events_schema, steps_schema
from pipeline.sql.catalog import connect_tables
from pipeline.sql.loader import load_queries

RUN_DEFAULTS: dict[str, Any] = {
    "batch_id": "batch",
    "sweep_id": None,
    "simulator": "micro",
    "scenario": "queue",
    "experiment": "free_road",
    "model": "iidm",
    "a_max": 1.5,
    "kind": "acc",
    "share": 0.0,
    "placement": "random",
    "pattern": None,
    "seed": 0,
    "replicate": 0,
    "dt_s": 0.05,
    "duration_s": 60.0,
    "count_window_start_s": 0.0,
    "count_window_s": 60.0,
    "config_json": "{}",
    "created_at": "2026-12-12T00:00:00Z",
    "code_version": "test",
    "warnings": None,
}


def runs_table(rows: Sequence[dict[str, Any]]) -> pa.Table:
    """Runs rows; a run without a ``case_id`` gets its run id less ``-rNNN`` (the replicates
    of one batch are one case)."""
    full = [
        {"case_id": re.sub(r"-r[0-9]+$", "", str(row.get("run_id", ""))), **RUN_DEFAULTS, **row}
        for row in rows
    ]
    return pa.Table.from_pylist(full, schema=RUNS_SCHEMA)


def crossing_times(headways_s: Sequence[float], green_s: float = 0.0) -> list[float]:
    """Crossing times whose headways (the first from green) are the given ones."""
    return [green_s + t for t in itertools.accumulate(headways_s)]


def detector_events(
    run_id: str,
    times_s: Sequence[float],
    vtypes: Sequence[str] | None = None,
    source: str = "x0",
    first_veh_id: int = 0,
) -> list[dict[str, Any]]:
    vtypes = vtypes or ["ordinary"] * len(times_s)
    return [
        {
            "run_id": run_id,
            "t": t,
            "kind": "detector",
            "source": source,
            "veh_id": first_veh_id + i,
            "vtype": vtype,
            "v": 10.0,
            "gap": 20.0,
            "detail": None,
        }
        for i, (t, vtype) in enumerate(zip(times_s, vtypes, strict=True))
    ]


def signal_event(run_id: str, t: float, source: str, state: str) -> dict[str, Any]:
    return {
        "run_id": run_id,
        "t": t,
        "kind": "signal",
        "source": source,
        "veh_id": None,
        "vtype": None,
        "v": None,
        "gap": None,
        "detail": state,
    }


def step_row(run_id: str, t: float, veh_id: int, **values: Any) -> dict[str, Any]:
    row: dict[str, Any] = {
        "run_id": run_id,
        "t": t,
        "veh_id": veh_id,
        "vtype": "ordinary",
        "edge": "main",
        "lane": "main",
        "x": 0.0,
        "v": 0.0,
        "a": 0.0,
        "gap": None,
        "leader_id": None,
        "cf_mode": "free",
        "platoon_id": None,
        "platoon_role": None,
    }
    row.update(values)
    return row


def connect(
    runs: pa.Table,
    events: Sequence[dict[str, Any]] = (),
    steps: Sequence[dict[str, Any]] = (),
    links: Sequence[dict[str, Any]] = (),
) -> duckdb.DuckDBPyConnection:
    # each metric view is created when a query first reads it (with the views it reads)
    return connect_tables(
        runs,
        events=pa.Table.from_pylist(list(events), schema=events_schema()),
        steps=pa.Table.from_pylist(list(steps), schema=steps_schema()),
        links=pa.Table.from_pylist(list(links), schema=LINKS_SCHEMA),
    )


def query(con: duckdb.DuckDBPyConnection, name: str, **variables: Any) -> list[dict[str, Any]]:
    """Rows of the SQL file ``name`` (any layer of ``queries/``) with the given DuckDB
    variables set."""
    for key, value in variables.items():
        con.execute(f"set variable {key} = ?", [value])
    try:
        return con.sql(sql(name)).to_arrow_table().to_pylist()
    finally:
        for key in variables:
            con.execute(f"reset variable {key}")


def sql(name: str) -> str:
    """The text of the SQL file ``name`` (any layer of ``queries/``)."""
    return load_queries().get(name).text


class Log:
    """The builders above, handed to tests as one fixture."""

    sql = staticmethod(sql)
    runs_table = staticmethod(runs_table)
    crossing_times = staticmethod(crossing_times)
    detector_events = staticmethod(detector_events)
    signal_event = staticmethod(signal_event)
    step_row = staticmethod(step_row)
    connect = staticmethod(connect)
    query = staticmethod(query)


@pytest.fixture
def log() -> type[Log]:
    return Log


def _micro_available() -> bool:
    try:
        import simulators.micro
    except ImportError:
        return False
    return hasattr(simulators.micro, "simulate")


@pytest.fixture(scope="session")
def micro_con() -> Callable[..., duckdb.DuckDBPyConnection]:
    """Connection over real micro runs: ``micro_con(MicroConfig(...), ...)``."""
    if not _micro_available():
        pytest.skip("simulators.micro.simulate is not available: no real-run tests")
    from pipeline.run.runner import batch_id_for, case_id_for
    from pipeline.store.store import _stored_runs
    from simulators.micro import simulate

    def build(*configs: Any) -> duckdb.DuckDBPyConnection:
        results = [simulate(c) for c in configs]
        runs = [
            _stored_runs(r.runs, batch_id_for("micro", c), case_id_for("micro", c), None, "t", [])
            for r, c in zip(results, configs, strict=True)
        ]
        return connect_tables(
            pa.concat_tables(runs),
            steps=pa.concat_tables([r.steps for r in results]),
            events=pa.concat_tables([r.events for r in results]),
        )

    return build
