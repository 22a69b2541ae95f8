"""The Python API: docs/python.md's worked example runs, and its numbers are the paper's."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pyarrow as pa
import pytest

import acclab

DOC = Path(__file__).resolve().parents[1] / "docs" / "python.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


def test_the_worked_example_runs(tmp_path: Path, capsys) -> None:
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        scope: dict = {}
        for block in _blocks():
            exec(compile(block, str(DOC), "exec"), scope)
    finally:
        os.chdir(cwd)
    assert (tmp_path / "cacc_share.png").stat().st_size > 10_000
    cacc = scope["cacc"]
    assert cacc["share"].to_list() == [0.0, 0.25, 0.5, 0.75, 1.0]
    medians = cacc["median"].to_list()
    # 0 %: Table 3's IIDM red light a_max 1.5 (the paper: 21); 100 % CACC: 36 (README)
    assert medians[0] == 21 and medians[-1] == 36
    assert medians == sorted(medians)  # more CACC, more vehicles
    assert cacc["orderings"].to_list() == [20] * 5  # the n behind each median
    assert "100 runs" in capsys.readouterr().out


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
