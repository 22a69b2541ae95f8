"""Every benchmark runs in its --smoke mode, and a number it prints meets an expectation
found without the benchmark's own arithmetic (no timed asserts: the machine is shared)."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _atspm(out: str) -> None:
    # two devices, each the atspm sample as it is: twice the sample's own numbers, as atspm
    # computed them (tests/fixtures/atspm/sample: 12 595 actuations, 344 split-failure
    # cycles, 5 split failures); the atspm half, when its environment exists, agrees
    counts = re.findall(r"^(acclab|atspm) counts: actuations (\d+) \| split-failure cycles "
                        r"(\d+) \| split failures (\d+)$", out, re.M)  # fmt: skip
    assert counts and counts[0][0] == "acclab", out
    for _who, actuations, cycles, failures in counts:
        assert (int(actuations), int(cycles), int(failures)) == (2 * 12595, 2 * 344, 2 * 5)
    assert len(counts) == 2 or "atspm: skipped" in out, out


def _catalog(out: str) -> None:
    # per store size: runs counted through the catalog = batches written (one run each);
    # one batch's events counted through the catalog = the rows its Parquet file holds
    line = r"^\s+(\d+)\s+[0-9.]+s\s+[0-9.]+s\s+[0-9.]+\s+[0-9.]+s\s+(\d+)\s+(\d+) \((\d+)\)$"
    rows = re.findall(line, out, re.M)
    assert [int(r[0]) for r in rows] == [10, 100], out
    for batches, runs, events, written in rows:
        assert int(runs) == int(batches)
        assert int(events) == int(written) > 0


def _cli_output(out: str) -> None:
    # 2000 rows asked for; each file written by `sql --out` holds them, read back with
    # pyarrow / line count / json
    assert "## printing 2000 rows x 14 columns" in out
    got = dict(re.findall(r"^--out \.(\w+):\s+[0-9.]+ s \((\d+) rows read back\)$", out, re.M))
    assert got == {"parquet": "2000", "csv": "2000", "json": "2000"}, out


def _macro(out: str) -> None:
    # the compiled loop equals the numpy transcription, and vehicles are conserved
    diff = re.search(r"^max \|loop - numpy\| .*: ([0-9.e+-]+)$", out, re.M)
    balance = re.search(r"^max vehicle balance error: ([0-9.e+-]+) veh$", out, re.M)
    assert diff and balance, out
    assert float(diff.group(1)) <= 1e-10 and float(balance.group(1)) <= 1e-9


def _sumo(out: str) -> None:
    # vehicle_steps come from the depart/arrive events, steps_rows from the steps log:
    # with no platoon manager the log must not change the traffic (bare == steps_getters)
    # and one row per vehicle per recorded second is vehicle_steps * 0.1 s / 1 s, less at
    # most one row per vehicle at either end (a few hundred vehicles in 120 s)
    modes = {m: (float(vs), int(rows)) for m, vs, rows in
             re.findall(r"^(\w+) \| [0-9.]+ \| [0-9.]+ \| ([0-9]+) \| [0-9]+ \| ([0-9]+) \|", out,
                        re.M)}  # fmt: skip
    assert set(modes) == {"bare", "controller", "manager", "study", "steps_getters"}, out
    # nor must the controller view (SUMO's detectors and vehroute output only observe)
    assert modes["bare"][0] == modes["steps_getters"][0] == modes["controller"][0] > 10_000
    assert modes["bare"][1] == modes["controller"][1] == modes["manager"][1] == 0
    assert modes["study"][1] == 0
    vehicle_s = modes["steps_getters"][0] * 0.1
    assert vehicle_s - 400 <= modes["steps_getters"][1] <= vehicle_s + 400


def _sweep(out: str) -> None:
    # the paper's penetration grid with 1 ordering: 3 models x 2 experiments x (2 kinds x
    # 5 shares x 1 ordering + 2 kinds at 100 % + the 0 % run) = 78 runs, one x0 row each;
    # the penetration table: 3 x 2 x 2 kinds x 7 shares (0, 10, 25, 50, 75, 90, 100 %) = 84
    assert float(re.search(r"^numba\s+iidm\s+([0-9.]+) M vehicle-updates/s", out, re.M)[1]) > 0
    counts = dict(re.findall(r"^query (\w+)\s+[0-9.]+ s \((\d+) rows\)$", out, re.M))
    assert counts["throughput"] == str(3 * 2 * (2 * 5 * 1 + 2 + 1)) == "78", out
    assert counts["penetration"] == str(3 * 2 * 2 * 7) == "84", out


CHECKS: dict[str, Callable[[str], None]] = {
    "atspm.py": _atspm,
    "catalog.py": _catalog,
    "cli_output.py": _cli_output,
    "macro.py": _macro,
    "sumo.py": _sumo,
    "sweep.py": _sweep,
}


def test_every_benchmark_is_checked() -> None:
    assert sorted(p.name for p in (ROOT / "benchmarks").glob("*.py")) == sorted(CHECKS)


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(CHECKS))
def test_benchmark_smoke(script: str, tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / script), "--smoke"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    CHECKS[script](proc.stdout)
