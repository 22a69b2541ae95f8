"""``acclab check`` over real stores (micro, a short SUMO run with platoons) and over stores
broken by hand, where a named data test must fail with the rows that break it."""

from __future__ import annotations

import shutil

import pyarrow as pa
import pytest
from typer.testing import CliRunner

import acclab
from cli import app
from pipeline.run.runner import SIMULATORS, batch_id_for, build_config, case_id_for, ensure_batch
from pipeline.sql.checks import data_test_names
from pipeline.store import store

runner = CliRunner()
MICRO = {"model": "iidm", "experiment": "red_light", "kind": "cacc", "share": 0.5,
         "n_vehicles": 20, "replicates": 2}  # fmt: skip


def check(data_dir, *args):
    return runner.invoke(app, ["--data-dir", str(data_dir), "check", *args])


def summary_rows(output: str) -> dict[str, tuple[int, str]]:
    """test name -> (failing rows, pass/FAIL) from the printed summary table."""
    rows = {}
    for line in output.splitlines():
        cells = [c.strip() for c in line.strip("│ ").split("│")]
        if len(cells) == 4 and cells[0] in data_test_names():
            rows[cells[0]] = (int(cells[2]), cells[3])
    return rows


@pytest.fixture(scope="module")
def micro_store(tmp_path_factory):
    data_dir = tmp_path_factory.mktemp("check_micro")
    ensure_batch(data_dir, "micro", build_config("micro", MICRO))
    return data_dir


def test_a_real_micro_store_passes_every_test(micro_store):
    r = check(micro_store)
    assert r.exit_code == 0, r.output
    rows = summary_rows(r.stdout)
    assert set(rows) == set(data_test_names()) and len(rows) >= 7
    assert all(v == (0, "pass") for v in rows.values()), rows
    assert f"{len(rows)} of {len(rows)} data tests pass over 2 run(s)" in r.stdout


def test_a_real_sumo_store_with_platoons_passes(tmp_path):
    config = {"share": 0.5, "kind": "cacc", "duration_s": 240.0, "max_time_s": 900.0}
    ensure_batch(tmp_path, "sumo", build_config("sumo", config))
    # the platoon test has followers to check: a pass is not vacuous
    roles = acclab.Store(tmp_path).sql("select platoon_role, count(*) as n from steps group by 1")
    assert dict(zip(*roles.to_dict(as_series=False).values(), strict=True))["follower"] > 0
    r = check(tmp_path)
    assert r.exit_code == 0, r.output
    assert all(v == (0, "pass") for v in summary_rows(r.stdout).values())


def _write_tampered_batch(data_dir):
    """A real micro result with one steps row repeated and one event of an unknown kind,
    stored as a verified, current batch (the checksums are those of the tampered files)."""
    config = build_config("micro", MICRO)
    result = SIMULATORS["micro"].load()[1](config)
    steps = pa.concat_tables([result.steps, result.steps.slice(5, 1)])
    first = result.events.slice(0, 1).to_pylist()[0]
    wrong = pa.Table.from_pylist([{**first, "kind": "wrong_kind"}], schema=result.events.schema)
    events = pa.concat_tables([result.events, wrong])
    store.write_batch(
        data_dir, batch_id_for("micro", config), type(result)(result.runs, steps, events),
        simulator="micro", config=config.model_dump(mode="json"), identity=config.identity(),
        case_id=case_id_for("micro", config), seed=0, sweep_id=None, simulate_s=0.0,
    )  # fmt: skip
    return result.steps.slice(5, 1).to_pylist()[0]


def test_a_tampered_batch_fails_the_named_tests_with_its_rows(tmp_path):
    key = _write_tampered_batch(tmp_path)
    r = check(tmp_path)
    assert r.exit_code == 1, r.output
    rows = summary_rows(r.stdout)
    assert rows["unique_steps_keys"] == (1, "FAIL")
    assert rows["accepted_values"] == (1, "FAIL")
    others = {k: v for k, v in rows.items() if k not in ("unique_steps_keys", "accepted_values")}
    assert all(v == (0, "pass") for v in others.values()), others
    assert f"{len(rows) - 2} of {len(rows)} data tests pass" in r.stdout
    # the failing rows are printed: the repeated key, the unknown kind
    assert key["run_id"] in r.stdout and "wrong_kind" in r.stdout
    # the Python API gives the same rows
    failing = acclab.Store(tmp_path).check()
    assert failing["unique_steps_keys"].to_dicts() == [
        {"run_id": key["run_id"], "veh_id": key["veh_id"], "t": key["t"], "n_rows": 2}
    ]
    assert failing["accepted_values"].to_dicts() == [
        {"table_name": "events", "column_name": "kind", "value": "wrong_kind", "n_rows": 1}
    ]
    assert all(failing[k].height == 0 for k in others)


def _sweep(data_dir, name, models):
    r = runner.invoke(
        app,
        ["--data-dir", str(data_dir), "sweep", "micro", "--set", f"model={models}",
         "--set", "n_vehicles=20", "--replicates", "1", "--workers", "1", "--name", name],
    )  # fmt: skip
    assert r.exit_code == 0, r.output


def test_a_study_with_a_removed_batch_fails_study_batches_exist(tmp_path):
    _sweep(tmp_path, "other", "helly")
    before = {p.name for p in store.complete_batches(tmp_path)}
    _sweep(tmp_path, "pair", "iidm,gipps")
    assert check(tmp_path, "--study", "pair").exit_code == 0
    batches = [p for p in store.complete_batches(tmp_path) if p.name not in before]
    assert len(batches) == 2
    gone = batches[0].name
    shutil.rmtree(batches[0])
    r = check(tmp_path)
    assert r.exit_code == 1, r.output
    assert summary_rows(r.stdout)["study_batches_exist"] == (1, "FAIL")
    assert gone in r.stdout and "pair" in r.stdout
    failing = acclab.Store(tmp_path).check()["study_batches_exist"]
    assert failing.select("study_id", "batch_id").rows() == [("pair", gone)]
    # another study is checked against its own record only
    assert check(tmp_path, "--study", "other").exit_code == 0
    # the study itself cannot be read any more: bad input, one line, exit 2
    r = check(tmp_path, "--study", "pair")
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1, r.output


def test_bad_input_is_one_line_and_exit_2(micro_store, tmp_path):
    for data_dir, args in [(micro_store, ["--study", "nope"]), (tmp_path / "none", [])]:
        r = check(data_dir, *args)
        assert r.exit_code == 2, r.output
        assert r.stdout == "" and len(r.stderr.strip().splitlines()) == 1, r.output


def test_a_study_is_checked_alone(tmp_path):
    """With --study only the study's batches are read: a tampered batch outside it fails the
    whole store's check, not the study's."""
    _write_tampered_batch(tmp_path)
    _sweep(tmp_path, "one", "helly")
    assert check(tmp_path).exit_code == 1
    r = check(tmp_path, "--study", "one")
    assert r.exit_code == 0, r.output
    assert "data tests pass over 1 run(s)" in r.stdout
