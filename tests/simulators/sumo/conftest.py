"""Shared short SUMO runs (a few simulated minutes) for the SUMO tests."""

from __future__ import annotations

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
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("sumo-cache")


@pytest.fixture(scope="session")
def cacc_config(cache_dir: Path) -> SumoConfig:
    return short_config(cache_dir, share=0.5, kind="cacc", platoon_links="base")


@pytest.fixture(scope="session")
def cacc_run(cacc_config: SumoConfig) -> SimulationResult:
    return simulate(cacc_config)


@pytest.fixture(scope="session")
def acc_run(cache_dir: Path) -> SimulationResult:
    return simulate(short_config(cache_dir, share=0.5, kind="acc"))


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
