"""The CLI around studies: names checked before any work, unknown study ids refused before
anything is written, garbled records set aside with one line, --study on every analyze
topic, and the arterial printer on tables without rows."""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import pyarrow as pa
import pytest
from rich.console import Console
from typer.testing import CliRunner

import cli
from pipeline.store import studies as records
from pipeline.store.store import QUARANTINE_DIR, STUDIES_DIR, store_root

runner = CliRunner()


def invoke(data_dir: Path, *args: str):
    return runner.invoke(cli.app, ["--data-dir", str(data_dir), *args])


def one_line(r, *words: str) -> None:
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.output, r.stderr
    for word in words:
        assert word in lines[0], lines[0]


def listing(path: Path) -> list[str]:
    return sorted(str(p.relative_to(path)) for p in path.rglob("*")) if path.exists() else []


@pytest.fixture
def store_copy(study_store, tmp_path: Path):
    """A private copy of the shared study store (table3, macro, a 3-ordering penetration)."""
    target = tmp_path / "data"
    shutil.copytree(study_store.data_dir, target)
    return target, study_store.studies


@pytest.mark.parametrize("name", ["table3", "arterial", "penetration-1a2b3c4d", "Bad Name!"])
def test_a_sweep_name_is_checked_before_any_work(tmp_path: Path, name: str):
    r = invoke(tmp_path / "d", "sweep", "micro", "--set", "share=0,0.5", "--name", name)
    one_line(r, repr(name) if name != "Bad Name!" else "study name")
    assert not (tmp_path / "d").exists()  # nothing run, nothing written


def test_a_sweep_cannot_take_over_a_built_in_study(store_copy):
    data_dir, _ = store_copy
    before = (store_root(data_dir) / STUDIES_DIR / "table3.json").read_bytes()
    one_line(invoke(data_dir, "sweep", "micro", "--name", "table3"), "reserved")
    assert (store_root(data_dir) / STUDIES_DIR / "table3.json").read_bytes() == before


def test_unknown_study_names_and_ids_write_nothing(store_copy, tmp_path: Path):
    data_dir, ids = store_copy
    out = tmp_path / "figs" / "deeper"
    one_line(invoke(data_dir, "report", "--study", "foo=bar", "--out", str(tmp_path / "r.html")),
             "'foo'")  # fmt: skip
    assert not (tmp_path / "r.html").exists()
    one_line(invoke(data_dir, "plot", "all", "--study", "penetration=nope", "--out", str(out)),
             "no study 'nope'")  # fmt: skip
    one_line(invoke(data_dir, "plot", "all", "--study", "penetration=table3", "--out", str(out)),
             "kind 'table3'")  # fmt: skip
    assert not (tmp_path / "figs").exists()
    # a figure that fails for want of data leaves no folder it made either
    one_line(invoke(data_dir, "plot", "queues", "--out", str(out)), "arterial")
    assert not (tmp_path / "figs").exists()
    # the known variant id works
    r = invoke(data_dir, "plot", "throughput-share", "--study", f"penetration={ids['penetration']}",
               "--out", str(out))  # fmt: skip
    assert r.exit_code == 0, r.output
    assert (out / "throughput_share.png").is_file()


@pytest.mark.slow
def test_a_missing_study_suggests_the_variant_in_the_store(store_copy, tmp_path: Path):
    """After a small arterial study, plot and report point at --study arterial=<its id>."""
    data_dir, _ = store_copy
    table3 = records.load(data_dir, "table3")
    assert table3 is not None
    records.save(data_dir, "arterial-1a2b3c4d", "arterial", "arterial",
                 {"seeds": [1], "shares": [0.5], "duration_s": 120.0}, table3.roles)  # fmt: skip
    r = invoke(data_dir, "plot", "queues", "--out", str(tmp_path / "f"))
    one_line(r, "--study arterial=arterial-1a2b3c4d")
    r = invoke(data_dir, "report", "--no-figures", "--out", str(tmp_path / "r.html"))
    assert r.exit_code == 0, r.output
    text = (tmp_path / "r.html").read_text()
    assert "--study arterial=arterial-1a2b3c4d" in text
    # the tables only, and the report says where its figures are
    assert "<img" not in text and "written with <code>--no-figures</code>" in text


def test_a_garbled_study_record_is_one_line_and_the_rest_works(store_copy):
    data_dir, _ = store_copy
    record = store_root(data_dir) / STUDIES_DIR / "table3.json"
    record.write_text("x\n1\n")  # what a CSV export over the record would leave
    r = invoke(data_dir, "studies", "-f", "json")
    assert r.exit_code == 0, r.output
    assert [ln for ln in r.stderr.splitlines() if ln.strip()] == [
        ln for ln in r.stderr.splitlines() if "store/studies/table3.json" in ln
    ]
    assert len(r.stderr.strip().splitlines()) == 1
    listed = {row["study"]: row for row in json.loads(r.stdout)}
    assert "table3" not in listed and "macro" in listed
    assert listed["macro"]["command"] == "acclab reproduce macro"
    assert not record.exists()
    assert any((store_root(data_dir) / QUARANTINE_DIR).glob("study-table3-*/table3.json"))
    r = invoke(data_dir, "sql", "select count(*) as n from runs", "--study", "macro", "-f", "json")
    assert r.exit_code == 0 and json.loads(r.stdout) == [{"n": 27}]
    one_line(invoke(data_dir, "analyze", "throughput", "--study", "table3"),
             "run `acclab reproduce throughput`")  # fmt: skip


@pytest.mark.parametrize("topic", ["throughput", "headways", "discharge", "fundamental", "safety"])
def test_every_analyze_topic_takes_study(study_store, topic: str):
    r = invoke(study_store.data_dir, "analyze", topic, "--study", "macro", "-f", "json")
    assert r.exit_code == 0, r.output
    body = json.loads(r.stdout)
    rows = body if isinstance(body, list) else [x for t in body.values() for x in t]
    runs = {row["run_id"] for row in rows if row.get("run_id") is not None}
    con_runs = json.loads(invoke(study_store.data_dir, "sql", "select run_id from runs",
                                 "--study", "macro", "-f", "json").stdout)  # fmt: skip
    # the macro study's runs only: its 9 micro runs (and, for throughput, the macro ones)
    assert runs and runs <= {row["run_id"] for row in con_runs}
    one_line(invoke(study_store.data_dir, "analyze", topic, "--study", "nope"), "'nope'")


def test_analyze_metric_offers_no_analysis():
    r = runner.invoke(cli.app, ["analyze", "metric", "compare"])
    assert r.exit_code == 2 and "compare" in r.stderr
    assert "compare" not in {m.value for m in cli.Metric}
    assert {"penetration", "travel_times", "route_trips"} <= {m.value for m in cli.Metric}


def test_the_arterial_printer_says_why_a_table_is_empty():
    from pipeline.commands.reproduce import ARTERIAL_TITLES, print_arterial

    empty = {name: pa.table({"x": pa.array([], pa.int64())}) for name in ARTERIAL_TITLES}
    buf = io.StringIO()
    print_arterial(empty, "table", Console(file=buf, width=300))
    text = buf.getvalue()
    for title in ARTERIAL_TITLES.values():
        assert f"{title}: empty (" in text, title
    paired = pa.table(
        {
            "class": ["all", "all", "equipped"],
            "comparison": ["cacc_vs_acc", "acc_vs_0", "cacc_vs_acc"],
            "mean_diff_s": [1.0, 2.0, 3.0],
        }
    )
    buf = io.StringIO()
    print_arterial({**empty, "paired": paired}, "table", Console(file=buf, width=300))
    shown = buf.getvalue()
    assert "cacc_vs_acc" in shown and "acc_vs_0" not in shown and "3.0" not in shown
