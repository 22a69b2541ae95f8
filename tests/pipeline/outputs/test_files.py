"""pipeline.outputs.files: one rule for every file the CLI writes, checked through the CLI too."""

import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli import app
from pipeline.errors import AcclabError
from pipeline.outputs import files as outputs

runner = CliRunner()


def invoke(data_dir: Path, *args: str):
    return runner.invoke(app, ["--data-dir", str(data_dir), *args])


def _names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_atomic_write_replaces_and_leaves_no_temp(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    outputs.write_text(target, "new")
    assert target.read_text() == "new"
    assert _names(tmp_path) == ["a.txt"]


def test_failure_inside_the_block_removes_the_temp_file(tmp_path):
    target = tmp_path / "a.bin"
    with pytest.raises(RuntimeError), outputs.atomic_target(target) as tmp:
        tmp.write_bytes(b"half")
        assert tmp.parent == tmp_path  # same directory: os.replace is a rename
        raise RuntimeError("the writer failed")
    assert _names(tmp_path) == []


def test_interrupt_inside_the_block_removes_the_temp_file(tmp_path):
    with pytest.raises(KeyboardInterrupt), outputs.atomic_target(tmp_path / "a") as tmp:
        tmp.write_bytes(b"half")
        raise KeyboardInterrupt
    assert _names(tmp_path) == []


def test_refused_targets(tmp_path):
    (tmp_path / "dir").mkdir()
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "real.txt").write_text("x")
    (tmp_path / "link.txt").symlink_to(tmp_path / "real.txt")
    (tmp_path / "file").write_text("x")
    cases = {
        tmp_path / "dir": "is a directory",
        tmp_path / "fifo": "not a regular file",
        Path("/dev/full"): "not a regular file",
        tmp_path / "link.txt": "symbolic link",
        tmp_path / "missing" / "x.csv": "does not exist",
        tmp_path / "file" / "x.csv": "(?i)not a directory",
        Path("/proc/acclab-test.csv"): "cannot write",
    }
    for target, message in cases.items():
        with pytest.raises(AcclabError, match=message):
            outputs.check_target(target)
    assert (tmp_path / "real.txt").read_text() == "x"
    assert _names(tmp_path) == ["dir", "fifo", "file", "link.txt", "real.txt"]


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> tuple[Path, str, str]:
    """A store with one run with steps and one without."""
    d = tmp_path_factory.mktemp("outputs") / "data"
    r = invoke(d, "run", "micro", "--set", "n_vehicles=6", "--duration", "4", "--steps", "every=10")
    assert r.exit_code == 0, r.output
    r = invoke(
        d, "run", "micro", "--set", "model=gipps", "--set", "n_vehicles=6", "--duration", "4",
        "--steps", "none",
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    ids = invoke(d, "sql", "select run_id from runs order by model desc", "-f", "csv")
    with_steps, without = ids.stdout.split()[1:]
    return d, with_steps, without


def _bad(r, message: str) -> None:
    assert r.exit_code == 2, r.output
    assert message in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.output


def test_cli_outputs_refuse_bad_targets_and_write_nothing(store, tmp_path):
    data, run_id, _ = store
    (tmp_path / "dir").mkdir()
    os.mkfifo(tmp_path / "fifo.csv")
    (tmp_path / "afile").write_text("")
    cases = [
        (["report", "--out", str(tmp_path / "dir")], "is a directory"),
        (["report", "--out", str(tmp_path / "nope" / "r.html")], "does not exist"),
        (["view", run_id, "--out", "/dev/full"], "not a regular file"),
        (["view", run_id, "--out", str(tmp_path / "fifo.csv")], "not a regular file"),
        (["sql", "select 1 as a", "--out", str(tmp_path / "fifo.csv")], "not a regular file"),
        (["sql", "select 1 as a", "--out", str(tmp_path / "x.xlsx")], ".parquet, .csv or .json"),
        (["sql", "select 1 as a", "--out", "/proc/acclab.csv"], "cannot write"),
        (["plot", "amax", "--out", str(tmp_path / "afile")], "not a directory"),
    ]
    for args, message in cases:
        _bad(invoke(data, *args), message)
    assert _names(tmp_path) == ["afile", "dir", "fifo.csv"]
    assert _names(tmp_path / "dir") == []


def test_view_of_a_run_without_steps_leaves_nothing(store, tmp_path):
    data, _, without = store
    _bad(invoke(data, "view", without, "--out", str(tmp_path / "x.rrd")), "no steps")
    assert _names(tmp_path) == []


def test_view_align_start_round_trips(store, tmp_path):
    """--align-start once crashed on every run with duckdb 2 ("unfinished result")."""
    import pyarrow.parquet as pq
    from rerun.chunk import RrdReader

    data, run_id, _ = store
    out = tmp_path / "a.rrd"
    r = invoke(data, "view", run_id, "--align-start", "--out", str(out))
    assert r.exit_code == 0, r.output
    assert _names(tmp_path) == ["a.rrd"]
    # the run's steps, read from its parquet: the recording's clock runs from 0 to t_max - t_min
    batch_id = run_id.rsplit("-r", 1)[0]  # a run id is its batch id plus -rNNN
    steps = pq.read_table(data / "store" / batch_id / "steps.parquet")
    t_s = [
        t
        for rid, t in zip(steps["run_id"].to_pylist(), steps["t"].to_pylist(), strict=True)
        if rid == run_id
    ]
    times = []
    for chunk in RrdReader(out).stream():
        batch = chunk.to_record_batch()
        if "sim_time" in batch.schema.names:
            times += [
                d.total_seconds() for d in batch.column("sim_time").to_pylist() if d is not None
            ]
    assert times, "the recording has a sim_time timeline"
    assert min(times) == pytest.approx(0.0, abs=1e-9)
    assert max(times) == pytest.approx(max(t_s) - min(t_s), abs=1e-6)


def test_sql_out_writes_every_row_atomically(store, tmp_path):
    import json

    import pyarrow.parquet as pq

    data, _, _ = store
    query = "select range as i, range * 0.5 as half from range(70000)"
    for suffix in ("parquet", "csv", "json"):
        out = tmp_path / f"r.{suffix}"
        r = invoke(data, "sql", query, "--out", str(out))
        assert r.exit_code == 0, r.output
        assert "wrote 70000 rows" in r.stdout
        if suffix == "parquet":
            t = pq.read_table(out)
            assert t.num_rows == 70000 and t["half"][69999].as_py() == 34999.5
        elif suffix == "csv":
            lines = out.read_text().splitlines()
            assert lines[0] == "i,half" and len(lines) == 70001 and lines[-1] == "69999,34999.5"
        else:
            rows = json.loads(out.read_text())
            assert len(rows) == 70000 and rows[-1] == {"i": 69999, "half": 34999.5}
    assert _names(tmp_path) == ["r.csv", "r.json", "r.parquet"]


def test_new_outputs_get_the_umask_mode_and_replaced_ones_keep_theirs(tmp_path):
    mask = os.umask(0o027)
    try:
        outputs.write_text(tmp_path / "new.txt", "x")
    finally:
        os.umask(mask)
    assert (tmp_path / "new.txt").stat().st_mode & 0o777 == 0o640
    kept = tmp_path / "kept.txt"
    kept.write_text("old")
    kept.chmod(0o600)
    outputs.write_text(kept, "new")
    assert kept.stat().st_mode & 0o777 == 0o600 and kept.read_text() == "new"


def _hashes(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_no_output_is_written_into_the_store(store, tmp_path):
    """Every writer's check (pipeline.outputs.files) refuses a target that resolves inside
    the data directory's store, through a symbolic link too; the store is unchanged."""
    data, run_id, _ = store
    root = data / "store"
    batch = next(root.glob("micro-*"))
    (tmp_path / "link").symlink_to(root)
    before = _hashes(root)
    targets = [
        ["sql", "select 1 as x", "--out", str(batch / "events.parquet")],
        ["sql", "select 1 as x", "--out", str(root / "studies" / "table3.json")],
        ["sql", "select 1 as x", "--out", str(tmp_path / "link" / batch.name / "runs.parquet")],
        ["sql", "select 1 as x", "--out", str(root / "x.csv")],
        ["report", "--out", str(root / "report.html")],
        ["plot", "amax", "--out", str(root / "figures")],
        ["view", run_id, "--out", str(batch / "x.rrd")],
    ]
    for args in targets:
        _bad(invoke(data, *args), "is inside the store")
    assert _hashes(root) == before
    # the API's Store protects its store the same way
    import acclab

    other = tmp_path / "other"
    acclab.Store(other)
    with pytest.raises(AcclabError, match="inside the store"):
        outputs.check_target(other / "store" / "a.csv")
    assert outputs.check_target(tmp_path / "a.csv") == tmp_path / "a.csv"
