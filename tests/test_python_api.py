"""The Python API: docs/python.md's worked example runs, and its numbers are the paper's."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pytest

import acclab

DOC = Path(__file__).resolve().parents[1] / "docs" / "python.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


@pytest.mark.slow
def test_the_worked_example_runs_as_a_plain_script(tmp_path: Path) -> None:
    """docs/python.md's blocks, saved as example.py (no main guard) and run with
    ``python example.py``: the local sweep's worker processes must not run it again."""
    script = "\n".join(_blocks())
    assert "__main__" not in script
    (tmp_path / "example.py").write_text(script)
    # after the example, its table as JSON (for the assertions below)
    dump = "import json\njson.dump(cacc.to_dicts(), open('cacc.json', 'w'))\n"
    (tmp_path / "run_it.py").write_text(script + "\n" + dump)
    # two worker processes, whatever the suite's default (ACCLAB_WORKERS=1) and the cores
    env = {**os.environ, "PYTHONPATH": str(DOC.parents[1]), "ACCLAB_WORKERS": "2"}
    done = subprocess.run(
        [sys.executable, "run_it.py"], cwd=tmp_path, env=env, capture_output=True, text=True,
        timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    assert "100 runs, 5 batches simulated" in done.stdout
    assert (tmp_path / "cacc_share.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cacc = json.loads((tmp_path / "cacc.json").read_text())
    assert [r["share"] for r in cacc] == [0.0, 0.25, 0.5, 0.75, 1.0]
    medians = [r["median"] for r in cacc]
    # 0 %: Table 3's IIDM red light a_max 1.5 (the paper: 21); 100 % CACC: 36 (README)
    assert medians[0] == 21 and medians[-1] == 36
    assert medians == sorted(medians)  # more CACC, more vehicles
    assert [r["orderings"] for r in cacc] == [20] * 5  # the n behind each median
    # run again: every batch is in the store, nothing simulated
    again = subprocess.run(
        [sys.executable, "example.py"], cwd=tmp_path, env=env, capture_output=True, text=True,
        timeout=600,
    )  # fmt: skip
    assert again.returncode == 0 and "100 runs, 0 batches simulated" in again.stdout


def test_bad_input_raises_acclab_error_only(tmp_path: Path) -> None:
    from pydantic import ValidationError

    store = acclab.Store(tmp_path / "data")
    calls = [
        lambda: store.sweep("micro", {"share": [0.0]}, replicates=0),
        lambda: store.sweep("micro", {"share": [0.0]}, name="table3"),
        lambda: store.sweep("micro", {"share": [0.0]}, name="Not A Name"),
        lambda: store.reproduce("penetration", orderings=0),
        lambda: store.reproduce("arterial", seeds=(-1,)),
        lambda: store.reproduce("ordering", bogus=1),
        lambda: store.reproduce("nope"),
        lambda: store.run("micro", model="nope"),
        lambda: store.run("micro", a_max_mps2="fast"),
    ]
    for call in calls:
        with pytest.raises(acclab.AcclabError) as info:
            call()
        assert not isinstance(info.value, ValidationError)
        assert "\n" not in str(info.value)
    assert not (tmp_path / "data" / "store" / "studies").exists()


def test_reads_are_sandboxed_and_typed(tmp_path: Path) -> None:
    store = acclab.Store(tmp_path / "data")
    with pytest.raises(acclab.AcclabError, match="does not exist"):
        store.studies()
    result = store.run("micro", model="gipps", experiment="red_light")
    assert not result.cached and store.run("micro", model="gipps", experiment="red_light").cached
    frame = store.table("throughput", run_ids=list(result.run_ids))
    assert frame.filter(frame["detector"] == "x0")["vehicles"].to_list() == [21]  # the paper: 22
    assert isinstance(store.sql("select 1 as x", arrow=True), pa.Table)
    for bad in ("COPY (select 1) TO 'x.csv'", "select 1; select 2", "ATTACH 'a.duckdb'"):
        with pytest.raises(acclab.AcclabError):
            store.sql(bad)
    with pytest.raises(acclab.AcclabError, match="unknown table"):
        store.table("nope")
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "a.duckdb").exists()
