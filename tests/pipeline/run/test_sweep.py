"""Sweeps: grids, resumability after kill -9, and Dask runs equal to local runs."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pipeline.errors import AcclabError
from pipeline.run.assignments import parse_sets
from pipeline.run.sweep import SweepSpec, run_sweep, spec_from
from pipeline.sql.catalog import open_catalog
from pipeline.store.store import complete_batches, read_manifest

SMALL = {"n_vehicles": 12, "duration_s": 8.0, "record_every": 5}


def test_parse_assignments():
    items = ["model=gipps,iidm", "share=0.1,0.5", "detectors_m=[0,50],[0]"]
    grid = parse_sets(items, lists=True)
    assert grid == {"model": ["gipps", "iidm"], "share": [0.1, 0.5],
                    "detectors_m": [[0, 50], [0]]}  # fmt: skip
    with pytest.raises(AcclabError, match="--set"):
        parse_sets(["model"], lists=True)


def test_grid_points_and_validation():
    spec = SweepSpec(base=SMALL, grid={"model": ["gipps", "iidm"], "share": [0.1, 0.5, 0.9]},
                     replicates=4)  # fmt: skip
    assert len(spec.configs()) == 6
    assert all(c.replicates == 4 for c in spec.configs())
    assert spec.sweep_id == SweepSpec(**spec.model_dump()).sweep_id
    with pytest.raises(AcclabError, match="grid point"):
        SweepSpec(grid={"a_max_mps2": [1.0, -2.0]}).configs()
    with pytest.raises(AcclabError, match="no values"):
        SweepSpec(grid={"model": []}).configs()


def test_toml_spec(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('replicates = 3\n[base]\nexperiment = "free_road"\n[grid]\nmodel = ["helly"]\n')
    spec = spec_from("micro", toml_file=f, assignments=["share=0.5"])
    assert spec.replicates == 3 and spec.grid == {"model": ["helly"], "share": [0.5]}
    assert spec.base == {"experiment": "free_road"}


def test_sweep_runs_once_and_records_its_id(tmp_path):
    spec = SweepSpec(base=SMALL, grid={"share": [0.25, 0.75]}, replicates=3)
    first = run_sweep(tmp_path, spec, workers=2)
    assert (first.ran, first.cached, len(first.run_ids)) == (2, 0, 6)
    again = run_sweep(tmp_path, spec, workers=2)
    assert (again.ran, again.cached) == (0, 2) and again.run_ids == first.run_ids
    con = open_catalog(tmp_path)
    assert con.execute(
        "select count(*) from runs where sweep_id = ?", [spec.sweep_id]
    ).fetchone()[0] == 6  # fmt: skip
    assert con.execute("select count(*) from sweep_batches").fetchone()[0] == 2


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_killed_sweep_resumes_without_loss_or_duplicates(tmp_path, procs):
    """kill -9 of the sweep's process alone (not its process group): its fork server and
    workers go by themselves; the stored batches are whole and a re-run adds the rest."""
    n_points, reps = 6, 5
    args = [
        "sweep",
        "micro",
        "--set",
        f"seed={','.join(str(i) for i in range(n_points))}",
        "--set",
        "share=0.5",
        "--replicates",
        str(reps),
        "--steps",
        "all",
        "--workers",
        "2",
    ]
    cmd = [sys.executable, "-c", "from cli import main; main()", "--data-dir", str(tmp_path)]
    # with every fsync (the suite's stores skip them): what kill -9 leaves is what a user's
    # store would hold, and the batches take long enough to be killed mid-way
    env = {**os.environ, "ACCLAB_FSYNC": "1"}
    proc = subprocess.Popen(cmd + args, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)  # fmt: skip
    kids: list[int] = []
    try:
        deadline = time.time() + 120
        while time.time() < deadline and (
            len(complete_batches(tmp_path)) < 2 or len(kids) < 3  # fork server + 2 workers
        ):
            time.sleep(0.05)
            kids = procs.descendants(proc.pid)
        assert len(kids) >= 3, f"the sweep never started its workers: {kids}"
        os.kill(proc.pid, signal.SIGKILL)  # the parent only: nothing kills the workers but it
        proc.wait()
        deadline = time.monotonic() + 60  # a hang guard: they go within about a second
        left = [k for k in kids if procs.running(k)]
        while left and time.monotonic() < deadline:
            time.sleep(0.1)
            left = [k for k in left if procs.running(k)]
        assert not left, f"processes left behind by kill -9 of the sweep: {left}"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # cleanup only, after the assertion
    done_before = len(complete_batches(tmp_path))
    assert 2 <= done_before < n_points, "the sweep should have been killed mid-way"
    # what the catalog sees is complete: every batch holds all its rows
    for batch in complete_batches(tmp_path):
        manifest = read_manifest(batch)
        for table, rows in manifest["rows"].items():
            assert pq.read_metadata(batch / f"{table}.parquet").num_rows == rows
    resumed = subprocess.run([*cmd, *args, "-f", "json"], capture_output=True, text=True,
                             timeout=300)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    summary = json.loads(resumed.stdout)[0]
    assert summary["ran"] == n_points - done_before
    assert summary["already_stored"] == done_before
    con = open_catalog(tmp_path)
    n_runs, n_distinct = con.execute("select count(*), count(distinct run_id) from runs").fetchone()
    assert n_runs == n_distinct == n_points * reps
    per_run = con.execute(
        "select min(n), max(n) from (select run_id, count(*) as n from steps group by run_id)"
    ).fetchone()
    assert per_run == (60 * 1201, 60 * 1201)
    assert not [p for p in (tmp_path / "store").iterdir() if p.name.startswith(".tmp")]


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_kill_9_of_the_sweep_leaves_no_worker_simulating(tmp_path, procs):
    """Two batches that each take minutes: kill -9 of the sweep's process alone, and its
    workers are gone long before their batch could end by itself (the 15 s is a hang
    guard; they go within about a second: prctl PDEATHSIG and the workers' watch)."""
    args = ["sweep", "micro", "--set", "seed=1,2", "--set", "n_vehicles=120",
            "--set", "duration_s=120", "--replicates", "20000", "--steps", "none",
            "--workers", "2"]  # fmt: skip
    cmd = [sys.executable, "-c", "from cli import main; main()", "--data-dir", str(tmp_path)]
    proc = subprocess.Popen(cmd + args, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        kids: list[int] = []
        while time.monotonic() < deadline and len(kids) < 3:  # fork server + 2 workers
            time.sleep(0.1)
            kids = procs.descendants(proc.pid)
        assert len(kids) >= 3, f"the sweep never started its workers: {kids}"
        time.sleep(1.0)  # the workers are simulating
        assert proc.poll() is None and not complete_batches(tmp_path)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 15
        left = [k for k in kids if procs.running(k)]
        while left and time.monotonic() < deadline:
            time.sleep(0.1)
            left = [k for k in left if procs.running(k)]
        assert not left, f"processes left behind by kill -9 of the sweep: {left}"
        assert not complete_batches(tmp_path)  # no batch was finished after the kill
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def cluster():
    """One local Dask cluster (2 single-thread worker processes) for the module's tests."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as local_cluster:  # fmt: skip
        yield local_cluster


def test_dask_cluster_sweep_equals_local(tmp_path, cluster):
    spec = SweepSpec(base=SMALL, grid={"model": ["gipps", "iidm", "helly"], "share": [0.5]},
                     replicates=3)  # fmt: skip
    local = run_sweep(tmp_path / "local", spec, workers=1)
    remote = run_sweep(tmp_path / "dask", spec, scheduler=cluster.scheduler_address)
    assert remote.batch_ids == local.batch_ids and remote.run_ids == local.run_ids
    for batch_id in local.batch_ids:
        a = read_manifest(tmp_path / "local" / "store" / batch_id)
        b = read_manifest(tmp_path / "dask" / "store" / batch_id)
        assert a["sha256"]["steps.parquet"] == b["sha256"]["steps.parquet"]
        assert a["sha256"]["events.parquet"] == b["sha256"]["events.parquet"]
        # runs.parquet too: the time of writing is only in the manifest
        assert a["sha256"]["runs.parquet"] == b["sha256"]["runs.parquet"]
        ra = pq.read_table(tmp_path / "local" / "store" / batch_id / "runs.parquet")
        assert ra.column("batch_id").to_pylist() == [batch_id] * 3


def test_acclab_workers_is_the_default_pool_size(tmp_path, monkeypatch):
    """Unset: every core; N: N processes (1: none, the batches run in the calling process);
    anything else is one line, before the sweep writes anything."""
    import concurrent.futures as cf

    from pipeline.run import sweep

    monkeypatch.delenv("ACCLAB_WORKERS", raising=False)
    assert sweep.default_workers() == os.cpu_count()
    monkeypatch.setenv("ACCLAB_WORKERS", " 3 ")
    assert sweep.default_workers() == 3
    pools: list[int] = []

    class NoPool:  # records the size asked for and refuses, so nothing runs in a pool
        def __init__(self, max_workers, **kw):
            pools.append(max_workers)
            raise RuntimeError("no pool here")

    monkeypatch.setattr(cf, "ProcessPoolExecutor", NoPool)
    spec = SweepSpec(base=SMALL, grid={"share": [0.25, 0.75]})
    monkeypatch.setenv("ACCLAB_WORKERS", "1")
    assert len(run_sweep(tmp_path / "one", spec).run_ids) == 2 and pools == []
    monkeypatch.setenv("ACCLAB_WORKERS", "2")
    with pytest.raises(RuntimeError, match="no pool here"):
        run_sweep(tmp_path / "two", spec)
    assert pools == [2]
    for bad in ("0", "-1", "two", "1.5"):
        monkeypatch.setenv("ACCLAB_WORKERS", bad)
        with pytest.raises(
            AcclabError, match=f"ACCLAB_WORKERS must be a whole number from 1, not '{bad}'"
        ):
            run_sweep(tmp_path / "bad", spec)
        assert not (tmp_path / "bad").exists()  # nothing written
    assert run_sweep(tmp_path / "bad", spec, workers=1).ran == 2  # an explicit count wins


def test_unreachable_scheduler_is_one_line(tmp_path):
    spec = SweepSpec(base=SMALL, grid={"share": [0.5]})
    with pytest.raises(AcclabError, match="cannot reach Dask scheduler"):
        run_sweep(tmp_path, spec, scheduler="tcp://127.0.0.1:1", connect_timeout_s=0.2)


def _sweep_keys_on_cluster(client, prefix: str) -> tuple[list[str], list[str]]:
    """The sweep's task keys the scheduler holds, and those any worker holds (any state:
    queued, ready, executing, cancelled-but-still-running)."""

    def on_scheduler(dask_scheduler, prefix=prefix):
        return sorted(str(k) for k in dask_scheduler.tasks if str(k).startswith(prefix))

    def on_worker(dask_worker, prefix=prefix):
        return sorted(str(k) for k in dask_worker.state.tasks if str(k).startswith(prefix))

    held = client.run(on_worker)
    return client.run_on_scheduler(on_scheduler), sorted(k for ks in held.values() for k in ks)


@pytest.mark.slow
def test_a_signal_cancels_the_dask_sweep_on_the_cluster(tmp_path, cluster):
    """SIGTERM arrives when the first batch is in (SIGINT takes the same path: the handler of
    both raises in the main thread): the sweep raises SweepInterrupted, and
    the cluster (2 single-thread workers) drops every task of the sweep; the tasks that were
    running end (a thread cannot be stopped) and nothing else of the sweep runs, so the
    store holds fewer batches than the sweep has, each complete."""
    distributed = pytest.importorskip("distributed")
    from pipeline.run.sweep import SweepInterrupted

    n_points, signum = 12, signal.SIGTERM
    spec = SweepSpec(
        base={"n_vehicles": 120, "duration_s": 120.0, "record_every": 0},
        grid={"seed": list(range(n_points))}, replicates=100,
    )  # fmt: skip
    seen: list[int] = []

    def progress(done: int, total: int, label: str) -> None:
        if label.startswith("micro-"):  # a batch came back: now the signal
            seen.append(done)
            os.kill(os.getpid(), signum)

    with pytest.raises(SweepInterrupted) as caught:
        run_sweep(tmp_path, spec, scheduler=cluster.scheduler_address, progress=progress)
    assert caught.value.signum == signum and seen
    with distributed.Client(cluster.scheduler_address) as client:
        deadline = time.monotonic() + 120  # a hang guard: running tasks end first
        keys = _sweep_keys_on_cluster(client, spec.sweep_id)
        while (keys[0] or keys[1]) and time.monotonic() < deadline:
            time.sleep(0.2)
            keys = _sweep_keys_on_cluster(client, spec.sweep_id)
        assert keys == ([], []), f"tasks of the sweep left on the cluster: {keys}"
        stored = complete_batches(tmp_path)
        time.sleep(1.0)  # nothing of the sweep runs any more: the store stays as it is
        assert complete_batches(tmp_path) == stored
    # the batches that came back before the handler ran (one per worker at most, on a busy
    # machine) and the two that were running when it did; never the rest of the sweep
    assert 1 <= len(stored) <= 2 + 2 < n_points, [p.name for p in stored]
    assert caught.value.stored <= len(stored)
    for batch in stored:
        manifest = read_manifest(batch)
        for table, rows in manifest["rows"].items():
            assert pq.read_metadata(batch / f"{table}.parquet").num_rows == rows
    assert not [p for p in (tmp_path / "store").iterdir() if p.name.startswith(".tmp")]
