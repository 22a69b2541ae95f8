"""Importing a controller log: what is kept (a hand-made log mapped event by event), the
identity (content, not file name), and every refused input (one line, exit 2, nothing
written)."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import cli
from eventlog.schema import events_schema
from pipeline.errors import AcclabError
from pipeline.ingest.hires import import_hires
from pipeline.sql.catalog import open_catalog
from pipeline.sql.loader import run_sql

T0 = dt.datetime(2024, 4, 15, 7, 30, 0)


def at(seconds: float) -> dt.datetime:
    return T0 + dt.timedelta(seconds=seconds)


# (seconds after 07:30, device, event id, parameter)
LOG = [
    (0.0, 7, 1, 2),  # phase 2 begin green
    (0.4, 7, 82, 5),  # detector 5 on
    (1.2, 7, 81, 5),  # detector 5 off
    (2.0, 7, 43, 4),  # phase call, kept as 'controller'
    (10.0, 7, 4, 2),  # gap-out
    (10.0, 7, 8, 2),  # begin yellow
    (14.0, 7, 10, 2),  # begin red clearance
    (15.5, 7, 11, 2),  # end red clearance
    (16.0, 7, 305, 62),  # MAXTIME extension, kept
    (0.0, 9, 1, 6),  # a second device
    (3.0, 9, 82, 1),
    (3.5, 9, 81, 1),
]
CONFIG = [(7, 2, 5, "Presence"), (9, 6, 1, "Advance")]


def write_log(path: Path, rows=LOG, names=("TimeStamp", "DeviceId", "EventId", "Parameter")):
    cols = list(zip(*rows, strict=True)) if rows else [[], [], [], []]
    table = pa.table(
        {
            names[0]: pa.array([at(s) for s in cols[0]], pa.timestamp("us")),
            names[1]: pa.array(cols[1], pa.int64()),
            names[2]: pa.array(cols[2], pa.int64()),
            names[3]: pa.array(cols[3], pa.int64()),
        }
    )
    if path.suffix == ".csv":
        import pyarrow.csv as pacsv

        pacsv.write_csv(table, path)
    else:
        pq.write_table(table, path)
    return path


def write_config(path: Path, rows=CONFIG) -> Path:
    cols = list(zip(*rows, strict=True))
    pq.write_table(
        pa.table({"DeviceId": cols[0], "Phase": cols[1], "Parameter": cols[2],
                  "Function": cols[3]}),
        path,
    )  # fmt: skip
    return path


@pytest.fixture
def imported(tmp_path):
    data = tmp_path / "data"
    result = import_hires(data, write_log(tmp_path / "log.parquet"),
                          write_config(tmp_path / "config.parquet"))  # fmt: skip
    return data, result


def test_one_batch_per_device_with_its_events(imported):
    data, result = imported
    assert result.devices == ("7", "9") and len(result.batches) == 2
    assert result.n_events == len(LOG)
    con = open_catalog(data, notice=None)
    runs = run_sql(con, "select run_id, simulator, scenario from runs order by scenario")
    assert runs["simulator"].to_pylist() == ["hires", "hires"]
    assert runs["scenario"].to_pylist() == ["7", "9"]


def test_events_are_mapped_as_documented(imported):
    data, _ = imported
    con = open_catalog(data, notice=None)
    got = run_sql(
        con,
        """select e.t, e.kind, e.source, e.detail from events as e
        join runs as r using (run_id) where r.scenario = '7' order by e.t, e.kind""",
    )
    midnight = 7.5 * 3600
    assert list(zip(*[got[c].to_pylist() for c in got.column_names], strict=True)) == [
        (midnight, "detector_config", "5", "device=7;channel=5;phase=2;"
         "function=stop_bar_presence;lane=;distance_m=;label=Presence"),
        (midnight, "phase", "7", "phase=2;state=green"),
        (midnight + 0.4, "detector_on", "5", None),
        (midnight + 1.2, "detector_off", "5", None),
        (midnight + 2.0, "controller", "7", "event_id=43;parameter=4"),
        (midnight + 10.0, "phase", "7", "phase=2;state=yellow"),
        (midnight + 10.0, "phase_end", "7", "phase=2;reason=gap_out"),
        (midnight + 14.0, "phase", "7", "phase=2;state=red_clearance"),
        (midnight + 15.5, "phase", "7", "phase=2;state=red"),
        (midnight + 16.0, "controller", "7", "event_id=305;parameter=62"),
    ]  # fmt: skip


def test_stored_events_have_the_event_log_schema(imported):
    # the import builds its text columns as dictionaries; the file shows the plain schema
    _, result = imported
    for batch in result.batches:
        events = pq.read_table(batch.path / "events.parquet")
        assert events.schema == events_schema()
        assert pq.read_schema(batch.path / "events.parquet") == events_schema()


def test_hires_events_give_back_the_log(imported):
    """The view maps every stored event back to its Indiana code, time and device."""
    data, _ = imported
    con = open_catalog(data, notice=None)
    got = run_sql(con, "select timestamp, device, event_id, parameter from hires_events")
    back = sorted(zip(*[got[c].to_pylist() for c in got.column_names], strict=True))
    assert back == sorted((at(s), str(d), e, p) for s, d, e, p in LOG)


def test_detector_config_view(imported):
    data, _ = imported
    con = open_catalog(data, notice=None)
    got = run_sql(
        con, "select device, channel, phase, function, label from detector_config order by device"
    )
    assert got.to_pylist() == [
        {"device": "7", "channel": 5, "phase": 2, "function": "stop_bar_presence",
         "label": "Presence"},
        {"device": "9", "channel": 1, "phase": 6, "function": "advance_count",
         "label": "Advance"},
    ]  # fmt: skip


def test_identity_is_the_content_not_the_name(tmp_path, imported):
    data, first = imported
    copy = tmp_path / "renamed.parquet"
    copy.write_bytes((tmp_path / "log.parquet").read_bytes())
    again = import_hires(data, copy, tmp_path / "config.parquet")
    assert [b.batch_id for b in again.batches] == [b.batch_id for b in first.batches]
    assert all(b.cached for b in again.batches)
    other = import_hires(data, write_log(tmp_path / "other.parquet", LOG[:-1]),
                         tmp_path / "config.parquet")  # fmt: skip
    assert other.batches[0].batch_id == first.batches[0].batch_id  # device 7 is the same
    assert other.batches[1].batch_id != first.batches[1].batch_id


def test_csv_reads_like_parquet(tmp_path):
    data = tmp_path / "data"
    result = import_hires(data, write_log(tmp_path / "log.csv"))
    con = open_catalog(data, notice=None)
    got = run_sql(con, "select count(*) as n, min(timestamp) as t from hires_events")
    assert got.to_pylist() == [{"n": len(LOG), "t": at(0)}]
    assert result.n_detectors == 0


def _store_is_empty(data: Path) -> bool:
    store = data / "store"
    return not store.exists() or not [p for p in store.iterdir() if not p.name.startswith(".")]


def bad_cases(tmp_path: Path) -> dict[str, tuple[Path, Path | None, str]]:
    """name -> (events, config, words of the one-line error)."""
    good_log = write_log(tmp_path / "good.parquet")
    good_config = write_config(tmp_path / "good_config.parquet")
    empty = write_log(tmp_path / "empty.parquet", [])
    missing = tmp_path / "missing.parquet"
    pq.write_table(pa.table({"TimeStamp": [at(0)], "DeviceId": [1], "EventId": [1]}), missing)
    unknown_col = tmp_path / "unknown_col.parquet"
    pq.write_table(pa.table({"TimeStamp": [at(0)], "DeviceId": [1], "EventId": [1],
                             "Parameter": [2], "Extra": [0]}), unknown_col)  # fmt: skip
    backwards = write_log(tmp_path / "backwards.parquet", [LOG[0], LOG[2], LOG[1]])
    unknown_id = write_log(tmp_path / "unknown_id.parquet", [*LOG, (20.0, 7, 931, 0)])
    ghost = write_config(tmp_path / "ghost.parquet", [*CONFIG, (7, 2, 6, "Presence")])
    bad_function = write_config(tmp_path / "bad_function.parquet", [(7, 2, 5, "Loop")])
    text = tmp_path / "log.txt"
    text.write_text("x")
    return {
        "empty file": (empty, None, "has no events"),
        "missing column": (missing, None, "missing column 'Parameter'"),
        "unknown column": (unknown_col, None, "unknown column 'Extra'"),
        "backwards": (backwards, None, "timestamps go backwards for device 7"),
        "unknown event id": (unknown_id, None, "unknown event id 931"),
        "detector never reported": (good_log, ghost, "detector 6 of device 7 never reports"),
        "unknown function": (good_log, bad_function, "unknown Function 'Loop'"),
        "not parquet or csv": (text, None, "must be a .parquet or .csv file"),
        "good": (good_log, good_config, ""),
    }


@pytest.mark.parametrize(
    "name",
    ["empty file", "missing column", "unknown column", "backwards", "unknown event id",
     "detector never reported", "unknown function", "not parquet or csv"],
)  # fmt: skip
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, name):
    events, config, words = bad_cases(tmp_path)[name]
    data = tmp_path / "data"
    with pytest.raises(AcclabError, match=words.replace("(", r"\(")):
        import_hires(data, events, config)
    args = ["--data-dir", str(data), "import", "hires", str(events)]
    if config is not None:
        args += ["--config", str(config)]
    result = CliRunner().invoke(cli.app, args)
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and words in lines[0], result.stderr
    assert _store_is_empty(data)


def test_the_cli_imports_and_prints_the_batches(tmp_path):
    events, config, _ = bad_cases(tmp_path)["good"]
    data = tmp_path / "data"
    result = CliRunner().invoke(
        cli.app, ["--data-dir", str(data), "import", "hires", str(events), "--config", str(config)]
    )
    assert result.exit_code == 0, result.output
    assert "device 7: 10 events stored" in result.stdout  # 9 log events + 1 configuration
    assert not _store_is_empty(data)


def test_the_indiana_export_gives_back_the_files(imported):
    """hires_indiana and hires_indiana_config, the export for other ATSPM software, are the
    imported files again."""
    data, _ = imported
    con = open_catalog(data, notice=None)
    got = run_sql(con, 'select "TimeStamp", "DeviceId", "EventId", "Parameter" '
                       "from hires_indiana")  # fmt: skip
    rows = sorted(zip(*[got[c].to_pylist() for c in got.column_names], strict=True))
    assert rows == sorted((at(s), d, e, p) for s, d, e, p in LOG)
    cfg = run_sql(con, 'select "DeviceId", "Phase", "Parameter", "Function" '
                       "from hires_indiana_config")  # fmt: skip
    assert sorted(tuple(r.values()) for r in cfg.to_pylist()) == sorted(CONFIG)


def test_the_python_api_imports_and_reads_back(tmp_path):
    import acclab

    events, config, _ = bad_cases(tmp_path)["good"]
    lab = acclab.Store(tmp_path / "data")
    first = lab.import_hires(events, config)
    assert [r.cached for r in first] == [False, False] and len(first[0].run_ids) == 1
    assert [r.cached for r in lab.import_hires(events, config)] == [True, True]
    table = lab.table("detector_config")
    assert sorted(table["channel"].to_list()) == [1, 5]


def test_the_data_tests_pass_on_an_imported_store(tmp_path):
    """acclab check: kinds (controller included), runs, batches of an imported field log."""
    from pipeline.sql.checks import run_data_tests

    data = tmp_path / "data"
    sample = Path(__file__).resolve().parents[2] / "fixtures" / "atspm" / "sample"
    import_hires(data, sample / "events.parquet", sample / "config.parquet")
    con = open_catalog(data, notice=None)
    results = run_data_tests(con)
    assert results and all(r.passed for r in results), [
        (r.name, r.failing.to_pylist()[:3]) for r in results if not r.passed
    ]
    kinds = run_sql(con, "select distinct kind from events order by kind")["kind"].to_pylist()
    assert kinds == ["controller", "detector_config", "detector_off", "detector_on", "phase",
                     "phase_end"]  # fmt: skip


def test_the_import_reports_its_progress(tmp_path):
    # what the progress bar of `acclab import hires` shows: reading, then the events written
    # so far, up to every event of the log
    seen = []
    import_hires(tmp_path / "data", write_log(tmp_path / "log.parquet"),
                 write_config(tmp_path / "config.parquet"),
                 progress=lambda what, done, total: seen.append((what, done, total)))  # fmt: skip
    assert seen[0] == ("reading", 0, 1) and ("reading", 1, 1) in seen
    importing = [(done, total) for what, done, total in seen if what == "importing"]
    assert importing[-1] == (len(LOG), len(LOG))
    assert [d for d, _ in importing] == sorted(d for d, _ in importing)
