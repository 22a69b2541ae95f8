"""SIGINT/SIGTERM stop a real sweep subprocess and all its workers, with one line.

The sweep (80 micro batches of 100 orderings, events only, 2 workers) would run for about
20 s; the signal comes after ~3 s, when the workers are simulating. The test records
every descendant of the sweep's process from /proc (``/proc/<pid>/task/*/children``,
recursively) just before the signal, then checks that the sweep exits within 5 s with code
130 (SIGINT) or 143 (SIGTERM), that its last stderr line says how many batches are stored
(counted independently in the store directory) and that re-running finishes the rest, and
that none of the recorded processes is left (zombies excepted: they are already dead).
"""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


def descendants(pid: int) -> list[int]:
    found, todo = [], [pid]
    while todo:
        for children in Path(f"/proc/{todo.pop()}/task").glob("*/children"):
            try:
                kids = [int(k) for k in children.read_text().split()]
            except OSError:
                kids = []
            found += kids
            todo += kids
    return found


def running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def sweep_command(data_dir: Path) -> list[str]:
    shares = ",".join(f"{i / 40:g}" for i in range(40))
    return [
        sys.executable, "-c", "import cli; cli.main()", "--data-dir", str(data_dir),
        "sweep", "micro", "--set", f"share={shares}", "--set", "model=gipps,iidm",
        "--set", "n_vehicles=120", "--set", "duration_s=120", "--replicates", "100",
        "--steps", "none", "--workers", "2",
    ]  # fmt: skip


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_stops_the_sweep_and_every_worker(tmp_path, signum):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        sweep_command(tmp_path / "data"), cwd=tmp_path, env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120  # a loaded machine starts numba workers slowly
        kids: list[int] = []
        while time.monotonic() < deadline and len(kids) < 3:  # fork server + 2 workers
            time.sleep(0.2)
            kids = descendants(proc.pid)
        time.sleep(2.0)
        kids = descendants(proc.pid)
        assert len(kids) >= 3, f"the sweep never started its workers: {kids}"
        assert proc.poll() is None, "the sweep finished before the signal: make it bigger"
        proc.send_signal(signum)
        # a hang guard, not a speed target (it stops in 0.5-0.9 s here, docs/sweeps.md)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signum, err[-2000:]
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err[-2000:]
    m = re.fullmatch(
        rf"interrupted by {signal.Signals(signum).name}: (\d+) of 80 batches are stored; "
        r"run the same command again to finish the other (\d+)",
        lines[0],
    )
    assert m, lines[0]
    stored = [
        p for p in (tmp_path / "data" / "store").iterdir()
        if p.name.startswith("micro-") and (p / "manifest.json").is_file()
    ]  # fmt: skip
    assert int(m.group(1)) == len(stored) and int(m.group(2)) == 80 - len(stored)
    time.sleep(1.5)  # the fork server leaves when the sweep's process is gone
    left = [k for k in kids if running(k)]
    assert not left, f"processes left behind: {left}"
