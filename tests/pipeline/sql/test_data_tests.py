"""Data tests in the dbt sense over real stores: unique keys, accepted values, referential
integrity between the views (micro, macro and a short SUMO run with platoons)."""

from __future__ import annotations

import pytest

from pipeline.run.runner import build_config, ensure_batch
from pipeline.sql.catalog import open_catalog
from pipeline.sql.checks import run_data_tests
from pipeline.sql.loader import load_queries

EVENT_KINDS = {
    "detector", "signal", "platoon_join", "platoon_leave", "platoon_split",
    "platoon_leader_change", "depart", "arrive", "teleport", "collision", "queue",
    "emergency_braking", "emergency_stop", "sumo_statistics",
    "detector_config", "detector_on", "detector_off", "phase_config", "phase", "phase_end",
    "edge_exit",
}  # fmt: skip
ROLES = {"standalone", "leader", "follower"}


@pytest.fixture(scope="module")
def sumo_store(tmp_path_factory):
    data_dir = tmp_path_factory.mktemp("sumo_data")
    config = {"share": 0.5, "kind": "cacc", "duration_s": 240.0, "max_time_s": 900.0}
    ensure_batch(data_dir, "sumo", build_config("sumo", config))
    return data_dir


def _one(con, sql):
    return con.execute(sql).fetchone()[0]


@pytest.mark.parametrize("which", ["studies", "sumo"])
def test_keys_values_and_references(which, study_store, sumo_store):
    data_dir = study_store.data_dir if which == "studies" else sumo_store
    con = open_catalog(data_dir)
    assert _one(con, "select count(*) from runs") > 0
    # the data tests of queries/tests (dbt singular tests): each returns its failing rows
    results = run_data_tests(con)
    assert [r.name for r in results] == sorted(load_queries().tests) and len(results) >= 7
    for result in results:
        assert result.passed, (result.name, result.failing.to_pylist()[:5])
    # what is not a failing-rows query: the logs are not empty, the accepted values are met
    kinds = {k for (k,) in con.execute("select distinct kind from events").fetchall()}
    assert kinds and kinds <= EVENT_KINDS, kinds - EVENT_KINDS
    if which == "sumo":
        assert _one(con, "select count(*) from events where kind = 'platoon_join'") > 0
        roles = "select distinct platoon_role from steps where platoon_role is not null"
        assert {r for (r,) in con.execute(roles).fetchall()} == ROLES
    # tests/queries/test_data_tests_sql.py shows on a hand-made log that each one can fail
