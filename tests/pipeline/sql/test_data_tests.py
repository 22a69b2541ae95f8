"""Data tests in the dbt sense over real stores: unique keys, accepted values, referential
integrity between the views (micro, macro and a short SUMO run with platoons)."""

from __future__ import annotations

import pytest

from pipeline.run.runner import build_config, run_batch
from pipeline.sql.catalog import open_catalog

EVENT_KINDS = {
    "detector", "signal", "platoon_join", "platoon_leave", "platoon_split",
    "platoon_leader_change", "depart", "arrive", "teleport", "collision", "queue",
    "emergency_braking", "emergency_stop", "sumo_statistics",
}  # fmt: skip
VTYPES = {"ordinary", "acc", "cacc"}
ROLES = {"standalone", "leader", "follower"}


@pytest.fixture(scope="module")
def sumo_store(tmp_path_factory):
    data_dir = tmp_path_factory.mktemp("sumo_data")
    config = {"share": 0.5, "kind": "cacc", "duration_s": 240.0, "max_time_s": 900.0}
    run_batch(data_dir, "sumo", build_config("sumo", config))
    return data_dir


def _one(con, sql):
    return con.execute(sql).fetchone()[0]


@pytest.mark.parametrize("which", ["studies", "sumo"])
def test_keys_values_and_references(which, study_store, sumo_store):
    data_dir = study_store.data_dir if which == "studies" else sumo_store
    con = open_catalog(data_dir)
    assert _one(con, "select count(*) from runs") > 0
    # unique keys
    assert _one(con, "select count(*) - count(distinct run_id) from runs") == 0
    assert _one(con, "select count(*) from runs where batch_id is null or case_id is null") == 0
    dup = (
        "select count(*) from (select run_id, veh_id, t from steps group by all "
        "having count(*) > 1)"
    )
    assert _one(con, dup) == 0
    # accepted values
    kinds = {k for (k,) in con.execute("select distinct kind from events").fetchall()}
    assert kinds and kinds <= EVENT_KINDS, kinds - EVENT_KINDS
    vtypes = {v for (v,) in con.execute("select distinct vtype from steps").fetchall()}
    assert vtypes <= VTYPES
    ev_vtypes = {v for (v,) in con.execute(
        "select distinct vtype from events where vtype is not null").fetchall()}  # fmt: skip
    assert ev_vtypes <= VTYPES
    roles_sql = "select distinct platoon_role from steps where platoon_role is not null"
    roles = {r for (r,) in con.execute(roles_sql).fetchall()}
    assert roles <= ROLES
    # referential integrity: every log row belongs to a run, every run to a batch
    for table in ("steps", "events", "links"):
        orphans = f"select count(*) from {table} where run_id not in (select run_id from runs)"
        assert _one(con, orphans) == 0, table
    assert _one(con, "select count(*) from runs where batch_id not in "
                     "(select batch_id from batches)") == 0  # fmt: skip
    if which == "studies":
        missing = ("select count(*) from study_batches where batch_id not in "
                   "(select batch_id from batches)")  # fmt: skip
        assert _one(con, missing) == 0
    else:
        # SUMO: a platoon follower always has a leader in the same step
        orphan_followers = """
            select count(*) from steps f where f.platoon_role = 'follower' and not exists (
                select 1 from steps l where l.run_id = f.run_id and l.t = f.t
                  and l.platoon_id = f.platoon_id and l.platoon_role = 'leader')"""
        assert _one(con, orphan_followers) == 0
        assert _one(con, "select count(*) from events where kind = 'platoon_join'") > 0
