"""SIGINT/SIGTERM stop a real sweep subprocess and all its workers, with one line, and
re-running the same command finishes the sweep.

The sweep (20 micro batches of 5 orderings, events only, 2 workers) runs for several
seconds; the signal comes as soon as the first batch is stored, while the workers are
simulating. The test records every descendant of the sweep's process from /proc
(``/proc/<pid>/task/*/children``, recursively) just before the signal, then checks that the
sweep exits within :data:`STOP_GUARD_S` (a hang guard: ``communicate`` gives up and the test
fails; it stops in about a second here) with code 130 (SIGINT) or 143 (SIGTERM), that its
last stderr line says how many batches are stored (counted independently in the store
directory), that none of the recorded processes is left (zombies excepted: they are
already dead), and (after SIGINT) that the same command run again, under a hang guard
too, runs exactly the batches that were missing and leaves all 20 stored.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


N_BATCHES = 20
STOP_GUARD_S = 5.0  # the promise: the sweep is gone within 5 s of the signal


def sweep_command(data_dir: Path) -> list[str]:
    shares = ",".join(f"{i / 20:g}" for i in range(N_BATCHES // 2))
    return [
        sys.executable, "-c", "import cli; cli.main()", "--data-dir", str(data_dir),
        "sweep", "micro", "--set", f"share={shares}", "--set", "model=gipps,iidm",
        "--set", "n_vehicles=120", "--set", "duration_s=120", "--replicates", "5",
        "--steps", "none", "--workers", "2",
    ]  # fmt: skip


def stored_batches(data_dir: Path) -> list[Path]:
    store = data_dir / "store"
    if not store.is_dir():
        return []
    return [
        p for p in store.iterdir()
        if p.name.startswith("micro-") and (p / "manifest.json").is_file()
    ]  # fmt: skip


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_stops_the_sweep_and_every_worker(tmp_path, signum, procs):
    # every fsync on (the suite's stores skip them): the batches a user's sweep writes
    env = {**os.environ, "PYTHONPATH": str(ROOT), "ACCLAB_FSYNC": "1"}
    proc = subprocess.Popen(
        sweep_command(tmp_path / "data"), cwd=tmp_path, env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120  # a loaded machine starts numba workers slowly
        kids: list[int] = []
        while (
            time.monotonic() < deadline
            and proc.poll() is None
            and (
                len(kids) < 3 or not stored_batches(tmp_path / "data")  # fork server + 2 workers
            )
        ):
            time.sleep(0.05)
            kids = procs.descendants(proc.pid)
        assert len(kids) >= 3, f"the sweep never started its workers: {kids}"
        assert proc.poll() is None, "the sweep finished before the signal: make it bigger"
        proc.send_signal(signum)
        try:
            _, err = proc.communicate(timeout=STOP_GUARD_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the sweep was still running {STOP_GUARD_S:g} s after the signal")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signum, err[-2000:]
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err[-2000:]
    m = re.fullmatch(
        rf"interrupted by {signal.Signals(signum).name}: (\d+) of {N_BATCHES} batches are "
        r"stored; run the same command again to finish the other (\d+)",
        lines[0],
    )
    assert m, lines[0]
    stored = stored_batches(tmp_path / "data")
    assert int(m.group(1)) == len(stored) and int(m.group(2)) == N_BATCHES - len(stored)
    deadline = time.monotonic() + 30  # a hang guard: the fork server leaves within ~1 s
    left = [k for k in kids if procs.running(k)]
    while left and time.monotonic() < deadline:
        time.sleep(0.1)
        left = [k for k in left if procs.running(k)]
    assert not left, f"processes left behind: {left}"
    if signum != signal.SIGINT:
        return  # re-running after SIGTERM is the same code path: checked once, after Ctrl-C
    # re-running finishes: exactly the missing batches run, all of them are stored
    again = subprocess.run(
        [*sweep_command(tmp_path / "data"), "-f", "json"], cwd=tmp_path, env=env, text=True,
        capture_output=True, timeout=600,  # a hang guard
    )  # fmt: skip
    assert again.returncode == 0, again.stderr[-2000:]
    summary = json.loads(again.stdout)[0]
    assert (summary["ran"], summary["already_stored"]) == (N_BATCHES - len(stored), len(stored))
    assert len(stored_batches(tmp_path / "data")) == N_BATCHES
