"""Every benchmark runs in its --smoke mode and prints positive figures (no timed asserts)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# (script, a line pattern whose number must be a positive figure)
BENCHMARKS = {
    "catalog.py": r"^\s+100\s+([0-9.]+)s",
    "cli_output.py": r"^\s+csv:\s+([0-9.]+) s",
    "macro.py": r"^integrate \(loop\)\s+1\s+[0-9.]+\s+[0-9.]+\s+([0-9.e+]+)",
    "sumo.py": r"^bare \| [0-9.]+ \| [0-9.]+ \| ([0-9]+) \|",
    "sweep.py": r"^numba\s+iidm\s+([0-9.]+) M vehicle-updates/s",
}


@pytest.mark.parametrize("script", sorted(BENCHMARKS))
def test_benchmark_smoke(script: str, tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / script), "--smoke"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    match = re.search(BENCHMARKS[script], proc.stdout, re.M)
    assert match, proc.stdout
    assert float(match.group(1)) > 0
