"""The SQL sandbox: every known escape fails with one line, exit 2, no file.

The store is a real one (a tiny micro batch run through the CLI); every escape runs through
typer's CliRunner with the current directory inside the temporary directory, and the test
compares a listing of every file under it (names, sizes, bytes) before and after.
"""

import hashlib
from pathlib import Path

import duckdb
import pytest
from typer.testing import CliRunner

from cli import app
from pipeline.errors import AcclabError
from pipeline.sql import sandbox
from pipeline.sql.catalog import open_catalog

runner = CliRunner()


def invoke(data_dir: Path, *args: str):
    return runner.invoke(app, ["--data-dir", str(data_dir), *args])


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("sandbox") / "data"
    r = invoke(d, "run", "micro", "--set", "n_vehicles=8", "--duration", "5", "--steps", "every=20")
    assert r.exit_code == 0, r.output
    return d


def _snapshot(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _parquet(store: Path) -> Path:
    return next((store / "store").glob("micro-*/runs.parquet"))


ESCAPES = [
    (["sql", "COPY (select 1) TO 'x.csv'"], "not COPY"),
    (["sql", "ATTACH 'a.duckdb' AS a; CREATE TABLE a.t AS select 1"], "not 2 statements"),
    (["sql", "ATTACH 'a.duckdb' AS a"], "not ATTACH"),
    (["sql", "select * from read_csv('/etc/passwd')"], "Permission Error"),
    (["sql", "select 1; COPY (select 1) TO 'x.csv'"], "not 2 statements"),
    (["sql", "EXPLAIN ANALYZE COPY (select 1) TO 'x.csv'"], "not EXPLAIN"),
    (["sql", "INSTALL httpfs"], "not LOAD"),
    (["sql", "SET enable_external_access = true"], "not SET"),
    (["runs", "--where", "1=1; COPY (select 1) TO 'x.csv'"], "found ';'"),
    (
        ["plot", "throughput-share", "--out", "figs", "--where", "1=1; COPY (select 1) TO 'x.csv'"],
        "found ';'",
    ),
    (
        ["analyze", "throughput", "--where", "1=1); COPY (select 1) TO 'x.csv'; select (1"],
        "closes nothing",
    ),
    (
        ["analyze", "throughput", "--where", "1=1 -- ); COPY (select 1) TO 'x.csv'"],
        "without comments",
    ),
    (["runs", "--where", "exists (select * from read_csv('/etc/passwd'))"], "Permission Error"),
    (
        ["compare", "--a", "1=1); COPY (select 1) TO 'x.csv'; select (1", "--b", "1=1"],
        "--a takes one SQL expression",
    ),
    (
        ["analyze", "metric", "throughput", "--var", "x = 1; COPY (select 1) TO 'x.csv'; --=1"],
        "unknown variable 'x'",
    ),
]


@pytest.mark.parametrize(("args", "message"), ESCAPES, ids=[" ".join(a)[:50] for a, _ in ESCAPES])
def test_escape_fails_with_one_line_and_writes_nothing(store, args, message, monkeypatch):
    root = store.parent
    monkeypatch.chdir(root)
    before = _snapshot(root)
    r = invoke(store, *args)
    assert r.exit_code == 2, r.output
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert r.stderr.startswith("error: ") and message in r.stderr
    assert "Traceback" not in r.output
    assert _snapshot(root) == before


def test_copy_over_a_store_parquet_file_is_refused(store, monkeypatch):
    monkeypatch.chdir(store.parent)
    target = _parquet(store)
    before = target.read_bytes()
    r = invoke(store, "sql", f"COPY (select 1 as a) TO '{target}' (FORMAT parquet)")
    assert r.exit_code == 2 and "only SELECT" in r.stderr
    assert target.read_bytes() == before


def test_reading_the_store_still_works(store):
    r = invoke(store, "sql", "select count(*) as n from runs", "-f", "csv")
    assert r.exit_code == 0, r.output
    assert r.stdout == "n\n1\n"
    # the default micro config stores one run; its parquet is read through the views
    r = invoke(store, "sql", f"select count(*) as n from read_parquet('{_parquet(store)}')")
    assert r.exit_code == 0, r.output


def test_open_catalog_is_locked(store, tmp_path):
    con = open_catalog(store)
    assert sandbox.is_locked(con)
    for sql in (
        f"COPY (select 1) TO '{tmp_path / 'x.csv'}'",
        "select * from read_csv('/etc/passwd')",
        f"ATTACH '{tmp_path / 'a.duckdb'}' AS a",
        "SET enable_external_access = true",
        "SET lock_configuration = false",
        "LOAD httpfs",
    ):
        with pytest.raises(duckdb.Error):
            con.execute(sql)
    assert list(tmp_path.iterdir()) == []
    assert con.sql("select count(*) from runs").fetchall() == [(1,)]
    sandbox.lock_down(con, [tmp_path])  # idempotent: no error on a locked connection


@pytest.mark.parametrize(
    "sql",
    [
        "select 1",
        "with a as (select 1 as x) select * from a",
        "from runs",
        "values (1), (2)",
        "describe runs",
        "select ';' as semicolon",
        "select 1 -- a comment",
    ],
)
def test_check_query_accepts_one_select(sql):
    assert sandbox.check_query(None, sql) == sql


@pytest.mark.parametrize(
    ("sql", "message"),
    [
        ("select 1; select 2", "not 2 statements"),
        ("copy (select 1) to 'x'", "not COPY"),
        ("create table t as select 1", "not CREATE"),
        ("pragma version", "not PRAGMA"),
        ("explain select 1", "not EXPLAIN"),
        ("insert into t values (1)", "not INSERT"),
        ("   ", "empty"),
        ("selec 1", "SQL error"),
    ],
)
def test_check_query_refuses(sql, message):
    with pytest.raises(AcclabError, match=message):
        sandbox.check_query(None, sql)


@pytest.mark.parametrize(
    "text",
    [
        "model = 'iidm'",
        "model = 'a;b' and kind = ')'",
        "run_id in (select run_id from runs where share > 0.5)",
        "\"model\" = 'gipps'",
    ],
)
def test_check_expression_accepts(text):
    assert sandbox.check_expression(text) == text


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1=1; copy (select 1) to 'x'", "found ';'"),
        ("1=1); copy (select 1) to 'x'; select (1", "closes nothing"),
        ("1=1) or (1=1", "closes nothing"),
        ("(1=1", "unbalanced"),
        ("1=1 -- )", "comments"),
        ("1=1 /* x */", "comments"),
        ("", "empty"),
        ("1=1 union select 2", "one SQL expression"),
    ],
)
def test_check_expression_refuses(text, message):
    with pytest.raises(AcclabError, match=message):
        sandbox.check_expression(text)


def test_variables_come_from_the_metric_files():
    # read by hand from queries/: safety_steps.sql reads these two thresholds,
    # saturation.sql reads lost_time_positions, and builds on discharge_headways.sql
    assert {"ttc_threshold_s", "time_gap_threshold_s"} <= sandbox.variables_read_by("safety_steps")
    assert "lost_time_positions" in sandbox.variables_read_by("saturation")
    assert "ttc_threshold_s" not in sandbox.variables_read_by("throughput")
    sandbox.check_variables({"lost_time_positions": 4}, "saturation")
    with pytest.raises(AcclabError, match="unknown variable 'ttc_treshold_s'"):
        sandbox.check_variables({"ttc_treshold_s": 1.0}, "safety_steps")


def test_unknown_var_name_is_one_line(store):
    r = invoke(store, "analyze", "metric", "throughput", "--var", "no_such_knob=1")
    assert r.exit_code == 2 and "unknown variable 'no_such_knob'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


# ---------------------------------------------------------------- the API's connection, limits


def test_store_connect_is_the_sandbox_of_acclab_sql(store):
    """The API hands out the connection `acclab sql` uses: COPY into the store (where DuckDB
    itself may write) is refused, and no DuckDB relation or connection comes out of it."""
    import acclab

    before = _snapshot(store)
    con = acclab.Store(store).connect()
    target = store / "store" / "x.csv"
    for query in (
        f"COPY (select 1) TO '{target}'",
        f"COPY runs TO '{store / 'store' / 'studies' / 'table3.json'}'",
        "ATTACH ':memory:' AS m",
    ):
        with pytest.raises(AcclabError, match="only SELECT"):
            con.sql(query)
    result = con.sql("select count(*) as n from runs")
    assert result.fetchall() == [(1,)]
    assert not hasattr(result, "write_csv") and not hasattr(con, "connection")
    assert not hasattr(con, "cursor") and not hasattr(con, "register")
    assert not target.exists() and _snapshot(store) == before


def test_time_limit_stops_an_endless_query(store):
    import time

    import acclab

    con = acclab.Store(store).connect(timeout_s=1)
    endless = (
        "with recursive r(n) as (select 1 union all select n + 1 from r) select count(*) from r"
    )
    started = time.monotonic()
    with pytest.raises(AcclabError, match="time limit of 1 s"):
        con.sql(endless)
    assert time.monotonic() - started < 10
    assert con.sql("select 42 as x").fetchall() == [(42,)]  # the connection still works


def _sigint_noted() -> None:
    """What the C-level SIGINT handler does first: the signal's number in the wakeup pipe
    (Python's own handler runs later, on the main thread, if at all before DuckDB is done)."""
    import os
    import signal

    os.write(sandbox._Sigint.write_fd, bytes([signal.SIGINT]))


def test_a_sigint_noted_before_the_statement_starts_still_stops_it():
    """The watcher sees the SIGINT while no statement runs yet (DuckDB drops an interrupt
    that comes before a statement starts): the query that follows is stopped all the same,
    at once, not run to its end (about a minute on two cores)."""
    import time

    cross = "select sum(a.range * b.range) from range(100000) a, range(100000) b"
    con = duckdb.connect()
    sandbox.watch_sigint()
    try:
        _sigint_noted()
        started = time.monotonic()
        with pytest.raises(KeyboardInterrupt), sandbox.limited(con, sandbox.Limits()):
            time.sleep(0.3)  # the watcher has seen the SIGINT and interrupted nothing
            con.sql(cross).fetchall()
        assert time.monotonic() - started < 5
    finally:
        sandbox.unwatch_sigint()
    assert con.sql("select 42").fetchall() == [(42,)]  # no interrupt is left behind


def test_a_block_that_ends_although_sigint_came_is_still_interrupted():
    con = duckdb.connect()
    sandbox.watch_sigint()
    try:
        with pytest.raises(KeyboardInterrupt), sandbox.limited(con, sandbox.Limits()):
            _sigint_noted()
            assert con.sql("select 1").fetchall() == [(1,)]
    finally:
        sandbox.unwatch_sigint()


def test_memory_limit_stops_a_large_query(store):
    import acclab

    con = acclab.Store(store).connect(memory="50MB")
    with pytest.raises(AcclabError, match="memory limit of 50MB"):
        con.sql("select list(range) as l from range(20000000)")


def test_limits_in_the_cli_are_one_line(store):
    cross = "select sum(a.range * b.range) from range(100000) a, range(100000) b"
    for args, message in [
        (["sql", cross, "--timeout", "1"], "time limit of 1 s"),
        (["sql", "select list(range) from range(20000000)", "--memory", "50MB"], "50MB"),
        (["sql", "select 1", "--memory", "lots"], "--memory takes a size"),
        (["sql", "select 1", "--timeout", "0"], "--timeout takes a positive"),
    ]:
        r = invoke(store, *args)
        assert r.exit_code == 2, r.output
        assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_a_variable_of_the_wrong_type_is_named(store):
    r = invoke(store, "analyze", "metric", "safety_vehicles", "--var", "ttc_threshold_s=abc")
    assert r.exit_code == 2, r.output
    assert r.stderr.strip() == (
        "error: --var ttc_threshold_s takes a number (default 1.5), not 'abc'"
    )
    with pytest.raises(AcclabError, match="discharge_signal takes a text"):
        sandbox.check_variables({"discharge_signal": 3}, "discharge_headways")
    sandbox.check_variables({"ttc_threshold_s": 2, "discharge_signal": "signal_2"})


def test_a_materialized_view_writes_nothing_and_user_sql_still_cannot_create(store, monkeypatch):
    # hires_events (and detector_config) are materialized per connection: `acclab sql` over
    # them computes their temporary tables in memory, writes no file, and a user's own
    # CREATE TEMP TABLE is still refused
    root = store.parent
    monkeypatch.chdir(root)
    before = _snapshot(root)
    r = invoke(store, "sql", "select count(*) as n from hires_events where event_id = 82")
    assert r.exit_code == 0, r.output
    crossings = open_catalog(store).sql("select count(*) from events where kind = 'detector'")
    assert f"{crossings.fetchall()[0][0]}" in r.stdout
    r = invoke(store, "sql", "create temp table t as select 1")
    assert r.exit_code == 2 and "only SELECT" in r.stderr, r.output
    assert _snapshot(root) == before
