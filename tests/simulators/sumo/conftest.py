"""Shared short SUMO runs (a few simulated minutes) for the SUMO tests."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import duckdb
import pyarrow as pa
import pytest

from eventlog.schema import SimulationResult
from pipeline.sql.catalog import connect_tables
from simulators.sumo import SumoConfig, simulate

SHARED_SCENARIO = Path(__file__).resolve().parents[4] / "shared" / "data" / "north_bethesda"


def short_config(tmp_cache: Path, **kw: object) -> SumoConfig:
    """3 simulated minutes of demand, run until the network is empty."""
    base: dict[str, object] = {
        "duration_s": 180.0,
        "max_time_s": 1200.0,
        "cache_dir": tmp_cache,
        "seed": 3,
    }
    base.update(kw)
    return SumoConfig(**base)


@pytest.fixture(scope="session")
def cache_dir(shared_build) -> Path:
    """One scenario cache for the session (a sweep's workers share theirs the same way), so
    that a shared run's config is the config every worker builds."""
    return shared_build("sumo-cache", lambda directory: None)


@pytest.fixture(scope="session")
def cacc_config(cache_dir: Path) -> SumoConfig:
    return short_config(cache_dir, share=0.5, kind="cacc", platoon_links="base")


def _shared_run(
    shared_build: Callable[..., Path], name: str, config: SumoConfig
) -> SimulationResult:
    """``simulate(config)`` once per session: the first worker to ask writes its tables as
    Arrow IPC files, every worker reads them back (the same tables, schema and all)."""

    def build(directory: Path) -> None:
        result = simulate(config)
        for table, rows in result.tables().items():
            path = str(directory / f"{table}.arrow")
            with pa.OSFile(path, "wb") as sink, pa.ipc.new_file(sink, rows.schema) as writer:
                writer.write_table(rows)
        meta = {"extra": result.extra, "warnings": list(result.warnings)}
        (directory / "meta.json").write_text(json.dumps(meta))

    directory = shared_build(name, build)
    tables = {
        path.stem: pa.ipc.open_file(pa.memory_map(str(path))).read_all()
        for path in directory.glob("*.arrow")
    }
    meta = json.loads((directory / "meta.json").read_text())
    return SimulationResult(
        **tables, extra=meta["extra"], warnings=tuple(meta["warnings"])
    )  # fmt: skip


@pytest.fixture(scope="session")
def cacc_run(cacc_config: SumoConfig, shared_build) -> SimulationResult:
    return _shared_run(shared_build, "sumo-cacc-run", cacc_config)


@pytest.fixture(scope="session")
def acc_run(cache_dir: Path, shared_build) -> SimulationResult:
    return _shared_run(shared_build, "sumo-acc-run", short_config(cache_dir, share=0.5, kind="acc"))


def _connect(*results: SimulationResult) -> duckdb.DuckDBPyConnection:
    """A fresh DuckDB connection with the results registered as runs/steps/events."""
    tables = {
        name: pa.concat_tables([getattr(r, name) for r in results], promote_options="permissive")
        for name in ("runs", "steps", "events")
    }
    return connect_tables(**tables)


@pytest.fixture(scope="session")
def connect() -> Callable[..., duckdb.DuckDBPyConnection]:
    """Factory: ``connect(result, ...)`` -> DuckDB connection with the tables registered."""
    return _connect


@pytest.fixture(scope="session")
def short() -> Callable[..., SumoConfig]:
    """Factory: ``short(cache_dir, **overrides)`` -> a 3-minute config."""
    return short_config
