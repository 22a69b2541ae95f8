"""The store writes a batch whole or not at all, reproducibly."""

import json
import os

import pytest

from pipeline import store
from pipeline.catalog import open_catalog
from pipeline.runner import batch_id_for, build_config, run_batch

SMALL = {"n_vehicles": 10, "duration_s": 5.0, "replicates": 2, "share": 0.5, "kind": "cacc"}


def test_batch_layout_and_manifest(tmp_path):
    info = run_batch(tmp_path, "micro", build_config("micro", SMALL))
    path = tmp_path / "store" / info.batch_id
    assert sorted(p.name for p in path.iterdir()) == [
        "events.parquet",
        "manifest.json",
        "runs.parquet",
        "steps.parquet",
    ]
    manifest = json.loads((path / "manifest.json").read_text())
    assert manifest["rows"] == {"runs": 2, "steps": 2 * 10 * 101, "events": info.rows["events"]}
    assert manifest["config"]["n_vehicles"] == 10 and manifest["seed"] == 0
    assert manifest["code_version"].startswith("0.1.0")
    assert set(manifest["sha256"]) == {"runs.parquet", "steps.parquet", "events.parquet"}
    assert manifest["timings_s"]["simulate"] > 0
    assert not info.cached


def test_same_config_same_bytes(tmp_path):
    config = build_config("micro", SMALL)
    a = run_batch(tmp_path / "a", "micro", config)
    b = run_batch(tmp_path / "b", "micro", config)
    ma = json.loads((a.path / "manifest.json").read_text())["sha256"]
    mb = json.loads((b.path / "manifest.json").read_text())["sha256"]
    assert ma["steps.parquet"] == mb["steps.parquet"]
    assert ma["events.parquet"] == mb["events.parquet"]


def test_second_request_is_answered_from_the_store(tmp_path):
    config = build_config("micro", SMALL)
    first = run_batch(tmp_path, "micro", config)
    again = run_batch(tmp_path, "micro", config)
    assert again.cached and again.run_ids == first.run_ids
    con = open_catalog(tmp_path)
    assert con.execute("select count(*) from runs").fetchone()[0] == 2


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    config = build_config("micro", SMALL)
    calls = []

    def failing(table, path):
        calls.append(path.name)
        if len(calls) == 2:
            raise OSError("disk full")
        real(table, path)

    real = store.write_parquet
    monkeypatch.setattr(store, "write_parquet", failing)
    with pytest.raises(OSError, match="disk full"):
        run_batch(tmp_path, "micro", config)
    assert list((tmp_path / "store").iterdir()) == []
    assert open_catalog(tmp_path).execute("select count(*) from runs").fetchone()[0] == 0


def test_stale_temporary_directory_is_ignored_then_removed(tmp_path):
    config = build_config("micro", SMALL)
    batch_id = batch_id_for("micro", config)
    stale = tmp_path / "store" / f".tmp-{batch_id}-999999999-0"
    stale.mkdir(parents=True)
    (stale / "runs.parquet").write_bytes(b"half written")
    assert open_catalog(tmp_path).execute("select count(*) from runs").fetchone()[0] == 0
    run_batch(tmp_path, "micro", config)
    assert not stale.exists()
    assert os.listdir(tmp_path / "store") == [batch_id]


def test_coarse_step_warning_is_recorded_in_manifest_and_config(tmp_path):
    config = build_config("micro", {**SMALL, "dt_s": 0.25, "duration_s": 5.0})
    info = run_batch(tmp_path, "micro", config)
    assert info.warnings and "0.25 s" in info.warnings[0]
    manifest = json.loads((info.path / "manifest.json").read_text())
    assert manifest["warnings"] == list(info.warnings)
    con = open_catalog(tmp_path)
    stored = con.execute("select config_json from runs limit 1").fetchone()[0]
    assert json.loads(stored)["warnings"] == list(info.warnings)
    fine = run_batch(tmp_path, "micro", build_config("micro", SMALL))
    assert fine.warnings == ()
