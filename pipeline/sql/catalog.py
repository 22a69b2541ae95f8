"""One DuckDB connection with the views ``runs``, ``steps``, ``events``, ``links``.

The views read the Parquet files of the store's *verified, current* batches (see
``pipeline.store.store`` and ``pipeline.store.index``) through the staging SQL in
``queries/staging``.
A batch that fails verification is quarantined with one notice line; batches computed by
other code (stale) are left out, with one notice line saying how many there are and how to
list or remove them (``include_stale=True`` reads them too). A table no batch has yet
(``links`` before any macro run) is an empty view with the right columns. The connection
sees the store as it was when it was opened.

Selections restrict every view to a set of runs:

- ``study``: exactly the batches of one study (``pipeline.store.studies``); a missing, incomplete
  or stale study is an error naming the command that produces it;
- ``where``: an SQL predicate on the columns of ``runs`` (``model = 'iidm'``);
- ``run_ids``: explicit runs;
- ``batch_ids``: explicit batches (the one just run).

Also there: ``batches`` (batch_id, simulator, case_id, status current/stale),
``study_batches`` (study_id, name, batch_id, role) and ``sweep_batches`` (sweep_id,
batch_id). Every file of ``queries/intermediate`` and ``queries/final`` is a view of its
own name (``pipeline.sql.loader``: the order comes from each file's declared inputs), created
when a query first reads it (:func:`ensure_views`, called by ``pipeline.sql.loader.run_sql``),
so that opening a store of 10 000 batches does not bind 25 views over 10 000 files each.
A file whose header says ``-- materialized: per connection`` (``hires_events``, read by
every ATSPM measure) is computed once into an in-memory temporary table
``_materialized_<name>`` that its view reads; it is computed again when a tunable it reads
(itself or through its inputs) has another value than when it was computed. The temporary
table lives in the connection's memory (the sandbox allows no spill file) and goes with it.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import duckdb
import pyarrow as pa
import pyarrow.compute as pc

from eventlog.schema import LINKS_SCHEMA, RUNS_SCHEMA, events_schema, steps_schema
from pipeline.errors import AcclabError
from pipeline.sql.loader import (
    BASE_TABLE_ORDER,
    BASE_TABLES,
    Queries,
    SqlFile,
    load_queries,
    staging_sql,
    unsorted,
)
from pipeline.sql.sandbox import lock_down
from pipeline.store import index, studies
from pipeline.store.store import require_data_dir, store_root, sweep_batches

_EMPTY = {
    "runs": RUNS_SCHEMA,
    "steps": steps_schema(),
    "events": events_schema(),
    "links": LINKS_SCHEMA,
}

Notice = Callable[[str], None]
_shown: set[str] = set()


def stderr_notice(message: str) -> None:
    """The default: one line on stderr, once per process for the same message."""
    if message not in _shown:
        _shown.add(message)
        print(f"acclab: {message}", file=sys.stderr)


@dataclass
class _Pending:
    """What a catalog still has to do before its first read of an event log."""

    data_dir: Path
    state: index.StoreState
    chosen: pa.Array  # the ids of the batches whose files the views will read
    partial: bool  # runs were filtered out of whole batches
    runs: pa.Table  # what _runs_arrow holds
    notice: Notice
    done: bool = False


class Catalog:
    """A DuckDB connection over the store (``open_catalog``). It behaves as the connection
    (every attribute is the connection's) and creates each view the first time a query
    reads it: the metric views, and the views over the Parquet event logs, whose batches are
    checked against what was verified just before they are first read.

    Over in-memory tables (``connect_tables``: ``pending`` is None) the views are created
    the same way, as queries read them, and a materialized file stays an ordinary view."""

    def __init__(self, con: duckdb.DuckDBPyConnection, pending: _Pending | None) -> None:
        self.connection = con
        self._pending = pending
        # materialized view -> the values of its tunables when its table was computed
        self._materialized: dict[str, tuple[Any, ...]] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self.connection, name)

    @property
    def logs_pending(self) -> bool:
        """A store's catalog whose event-log views are not created yet."""
        return self._pending is not None and not self._pending.done

    def execute(self, query: str, parameters: Any = None) -> duckdb.DuckDBPyConnection:
        ensure_views(self, query)
        if parameters is None:
            return self.connection.execute(query)
        return self.connection.execute(query, parameters)

    def sql(self, query: str, **kwargs: Any) -> duckdb.DuckDBPyRelation:
        ensure_views(self, query)
        return self.connection.sql(query, **kwargs)

    query = sql


def open_catalog(
    data_dir: Path,
    *,
    where: str | None = None,
    study: str | None = None,
    run_ids: list[str] | None = None,
    batch_ids: list[str] | None = None,
    include_stale: bool = False,
    threads: int | None = None,
    metric_views: bool = False,
    notice: Notice | None = stderr_notice,
    memory_limit: str | None = None,
) -> Catalog:
    """A fresh in-memory DuckDB connection with the views over ``data_dir``'s store
    (``memory_limit``: DuckDB's, fixed before the sandbox locks the configuration)."""
    require_data_dir(data_dir)
    say = notice or (lambda _m: None)
    state = index.scan(data_dir, check_files=False)
    # a batch that fails verification has been named on stderr by pipeline.store.set_aside
    chosen = state.ids() if include_stale else state.ids(current=True)
    n_stale = state.n_stale
    if n_stale and not include_stale:
        say(
            f"{n_stale} stale batch(es) from other code are not read "
            "(`acclab runs --stale` lists them, `acclab prune --stale` removes them)"
        )
    if study is not None:
        chosen = pa.array(_study_batches(data_dir, study, state), pa.string())
    if batch_ids is not None:  # explicit batches: a list, never ids pasted into a predicate
        known = set(chosen.to_pylist())
        missing = [b for b in batch_ids if b not in known]
        if missing:
            raise AcclabError(f"no batch {missing[0]!r} in the store (see `acclab runs`)")
        chosen = pa.array(list(dict.fromkeys(batch_ids)), pa.string())
    if len(chosen) == state.n_batches:
        runs = state.runs
    else:
        runs = state.runs.filter(pc.is_in(state.runs.column("batch_id"), value_set=chosen))
    if run_ids:
        found = set(runs.column("run_id").to_pylist())
        missing = [r for r in run_ids if r not in found]
        if missing:
            raise AcclabError(f"no run {missing[0]!r} in the store (see `acclab runs`)")
        runs = runs.filter(pc.is_in(runs["run_id"], value_set=pa.array(run_ids, pa.string())))

    con = _new_connection()
    if threads:
        con.execute(f"set threads = {int(threads)}")
    # pipeline.sql.sandbox: reads the store, writes nowhere
    lock_down(con, [store_root(data_dir)], memory_limit=memory_limit)
    _register_tables(con, data_dir, state)
    con.register("_runs_arrow", runs)
    con.execute(f"create view _all_runs as {staging_sql('runs', '_runs_arrow')}")
    selection = f" where ({where})" if where else ""
    try:
        con.execute(f"create view runs as select * from _all_runs{selection}")
        if where:
            selected = con.sql("select distinct batch_id from runs").to_arrow_table()
            chosen = selected.column("batch_id").combine_chunks()
    except duckdb.Error as exc:
        raise AcclabError(f"bad run selection {where!r}: {_first_line(exc)}") from None
    if run_ids:
        chosen = pc.unique(runs.column("batch_id"))
        if isinstance(chosen, pa.ChunkedArray):
            chosen = chosen.combine_chunks()
    con.execute(CONFIG_CONTEXT_MACRO)
    pending = _Pending(data_dir, state, chosen, bool(where or run_ids), runs, say)
    catalog = Catalog(con, pending)
    if metric_views:
        create_metric_views(catalog)
    return catalog


def _materialize(catalog: Catalog) -> None:
    """Create the views over the event logs, after checking the files of the batches they
    read (a batch that fails is quarantined and leaves every view, runs included)."""
    pending = catalog._pending
    assert pending is not None  # only a store's catalog has event logs to check
    con = catalog.connection
    good, bad = index.check_batches(pending.data_dir, pending.state.batches_of(pending.chosen))
    if bad:
        gone = pa.array([b for b, _ in bad], pa.string())
        pending.runs = pending.runs.filter(
            pc.invert(pc.is_in(pending.runs["batch_id"], value_set=gone))
        )
        con.register("_runs_arrow", pending.runs)
    # steps first, as always: its CREATE VIEW completes a result the caller left unfetched
    # (DuckDB 2 refuses register() while one is pending; execute() finishes it)
    for table in BASE_TABLE_ORDER:
        files = [str(b.path / f"{table}.parquet") for b in good if table in b.tables]
        if files:
            source = parquet_source(table, files)
        else:
            source = f"_empty_{table}"
            con.register(source, pa.Table.from_batches([], schema=_EMPTY[table]))
        con.execute(f"create or replace view _all_{table} as {staging_sql(table, source)}")
        rows = " where run_id in (select run_id from runs)" if pending.partial or bad else ""
        con.execute(f"create or replace view {table} as select * from _all_{table}{rows}")
    pending.done = True


def parquet_source(table: str, files: list[str]) -> str:
    """The reader of one table's Parquet files, for its staging view.

    The file list is hand-quoted: CREATE VIEW cannot be prepared (DuckDB 2.0: "Unexpected
    prepared parameter. This type of statement can't be prepared!"), so it cannot be bound.
    steps changed schema (``odometer_m``): ``union_by_name`` reads a batch written before it
    beside a new one in either file order, the old one's rows null there; without it DuckDB
    takes the first file's columns (dropping the column, or failing on the old file)."""
    listed = ", ".join("'" + f.replace("'", "''") + "'" for f in files)
    by_name = ", union_by_name = true" if table == "steps" else ""
    return f"read_parquet([{listed}]{by_name})"


def connect_tables(
    runs: pa.Table | None = None,
    steps: pa.Table | None = None,
    events: pa.Table | None = None,
    links: pa.Table | None = None,
    *,
    metric_views: bool = False,
) -> Catalog:
    """A connection over in-memory tables instead of a store (tests, notebooks): the same
    views and metric views as :func:`open_catalog`, each created when a query first reads it
    (``metric_views=True``: all of them now; creating the sixty took most of a second, for
    the one or two a caller reads). ``runs`` may be what a simulator
    returns: missing store columns are filled (``batch_id`` and ``case_id`` = the run id
    less ``-rNNN``, so the replicates of one batch form one case)."""
    con = _new_connection()
    con.register("runs", conform_runs(runs if runs is not None else RUNS_SCHEMA.empty_table()))
    given = {"steps": steps, "events": events, "links": links}
    for name, table in given.items():
        con.register(name, table if table is not None else _EMPTY[name].empty_table())
    catalog = Catalog(con, None)
    if metric_views:
        create_metric_views(catalog)
    return catalog


def _new_connection() -> duckdb.DuckDBPyConnection:
    """An in-memory DuckDB connection with the settings of every catalog."""
    con = duckdb.connect(":memory:")
    con.execute("set enable_progress_bar = false")  # it would write into our tables
    # every ASOF join as a sorted merge: DuckDB otherwise rewrites one whose left side it
    # expects to be small into a join on the equality keys plus an arg_max, and misjudges
    # that side behind a filter on a list of run ids (a figure's crossings against a study's
    # steps log took 2.7 s instead of 0.3 s); the rows are the same either way
    con.execute("set asof_loop_join_threshold = 0")
    return con


def conform_runs(runs: pa.Table) -> pa.Table:
    """``runs`` in RUNS_SCHEMA, filling the columns the store adds when they are absent."""

    n = runs.num_rows
    ids = runs.column("run_id").to_pylist()
    configs = [re.sub(r"-r[0-9]+$", "", r) for r in ids]
    fill = {"batch_id": configs, "case_id": configs, "created_at": [""] * n,
            "code_version": [""] * n}  # fmt: skip
    columns = []
    for f in RUNS_SCHEMA:
        if f.name in runs.column_names:
            columns.append(runs.column(f.name).cast(f.type))
        elif f.name in fill:
            columns.append(pa.array(fill[f.name], f.type))
        else:
            columns.append(pa.nulls(n, f.type))
    return pa.Table.from_arrays(columns, schema=RUNS_SCHEMA)


def _study_batches(data_dir: Path, study_id: str, state: index.StoreState) -> list[str]:
    """The batch ids of a study that is ready (every batch present and current)."""
    status = study_status(data_dir, study_id, state)
    if not status.ready:
        how = studies.advice_for(data_dir, study_id, status.record)
        raise AcclabError(status.problem(study_id, how))
    return status.record.batch_ids  # type: ignore[union-attr]


def study_status(
    data_dir: Path, study_id: str, state: index.StoreState | None = None
) -> studies.StudyStatus:
    """Whether every batch of a study is in the store, verified and current."""
    record = studies.load(data_dir, study_id)
    if record is None:
        return studies.StudyStatus(None, (), ())
    state = state if state is not None else index.scan(data_dir)
    current = set(state.ids(current=True).to_pylist())
    stale = set(state.ids(current=False).to_pylist())
    ids = record.batch_ids
    return studies.StudyStatus(
        record,
        missing=tuple(b for b in ids if b not in current and b not in stale),
        stale=tuple(b for b in ids if b in stale),
    )


def _register_tables(con: duckdb.DuckDBPyConnection, data_dir: Path, state) -> None:
    table = state.table
    status = pc.if_else(state.current_mask, "current", "stale")
    con.register(
        "batches",
        pa.table(
            {
                "batch_id": table.column("batch_id"),
                "simulator": table.column("simulator"),
                "case_id": table.column("case_id"),
                "status": status,
            },
            schema=pa.schema(
                [(n, pa.string()) for n in ("batch_id", "simulator", "case_id", "status")]
            ),
        ),
    )
    records = studies.all_studies(data_dir)
    rows = [(r.study_id, r.name, b, role) for r in records for b, role in r.roles.items()]
    con.register(
        "study_batches",
        pa.table(
            {name: [row[i] for row in rows] for i, name in
             enumerate(("study_id", "name", "batch_id", "role"))},
            schema=pa.schema([(n, pa.string()) for n in ("study_id", "name", "batch_id", "role")]),
        ),
    )  # fmt: skip
    pairs = sweep_batches(data_dir)
    con.register(
        "sweep_batches",
        pa.table(
            {"sweep_id": [p[0] for p in pairs], "batch_id": [p[1] for p in pairs]},
            schema=pa.schema([("sweep_id", pa.string()), ("batch_id", pa.string())]),
        ),
    )


# config_context(config_json, keys): 12 hex digits naming the configuration less ``keys``
# (a table's axes), so that a table groups by everything else and never averages runs of
# different configurations into one cell.
CONFIG_CONTEXT_MACRO = """
create or replace macro config_context(config_json, drop_keys) as left(md5(cast(map_from_entries(
    list_sort(list_filter(
        map_entries(json_transform(config_json, '"MAP(VARCHAR, JSON)"')),
        lambda e: not list_contains(drop_keys, e.key)
    ))) as varchar)), 12)
"""


def create_metric_views(con: Any, queries: Queries | None = None) -> None:
    """Every view of ``queries/intermediate`` and ``queries/final``, in the order their
    declared inputs give (``queries``: another folder's files, for tests). Usually not
    needed: :func:`ensure_views` creates just the views a query reads, which keeps opening a
    big store cheap."""
    if isinstance(con, Catalog) and con.logs_pending:
        _materialize(con)
    raw = con.connection if isinstance(con, Catalog) else con
    raw.execute(CONFIG_CONTEXT_MACRO)
    queries = queries or load_queries()
    for name in queries.order:
        _create_view(raw, queries.views[name])
    if isinstance(con, Catalog):  # plain views again: ensure_views computes their tables
        con._materialized.clear()


def ensure_views(con: Any, sql: str) -> None:
    """Create the views that ``sql`` reads (the views of the SQL files, with the views they
    declare as inputs, and the event-log views they read), once; on a :class:`Catalog`, a
    materialized file's table is computed here (again when its tunables changed). ``con`` is
    a :class:`Catalog` or a plain connection over tables."""
    queries = load_queries()
    names = referenced_names(sql)
    wanted = queries.closure(sorted(names & set(queries.views)))
    needs_logs = bool(names & BASE_TABLES) or bool(queries.base_tables(wanted))
    raw = con.connection if isinstance(con, Catalog) else con
    if isinstance(con, Catalog) and needs_logs and con.logs_pending:
        _materialize(con)
    if not wanted:
        return
    existing = {v for (v,) in raw.execute("select view_name from duckdb_views()").fetchall()}
    todo = [n for n in wanted if n not in existing]
    if todo:
        raw.execute(CONFIG_CONTEXT_MACRO)
        for name in todo:
            _create_view(raw, queries.views[name])
    if isinstance(con, Catalog) and con._pending is not None:  # a store's catalog
        for name in wanted:  # in creation order: an input's table before its reader's
            if queries.views[name].materialized:
                _ensure_materialized(con, queries, name)


def _ensure_materialized(catalog: Catalog, queries: Queries, name: str) -> None:
    """Compute a materialized view's table, unless it holds the rows for the tunables the
    connection has now; then point the view at it."""
    raw = catalog.connection
    variables = queries.variables(name)
    values: tuple[Any, ...] = ()
    if variables:
        listed = ", ".join(f"getvariable('{v}')" for v in variables)
        values = tuple(raw.execute(f"select {listed}").fetchall()[0])
    if catalog._materialized.get(name, ...) == values:
        return
    sql = queries.views[name]
    table = f"_materialized_{name}"
    try:
        # the file's own rows, without its final sort: every reader partitions, orders or
        # aggregates them itself, and sorting a big log (hires_events) took as long as
        # deriving it (rows come out sorted from run_metric, which runs the file's text)
        raw.execute(f'create or replace view "{name}" as {unsorted(sql.text)}')
        raw.execute(f'create or replace temp table "{table}" as from "{name}"')
        raw.execute(f'create or replace view "{name}" as from "{table}"')
    except duckdb.Error as exc:
        raise AcclabError(f"{sql.label}: {_first_line(exc)}") from None
    catalog._materialized[name] = values


def _create_view(con: duckdb.DuckDBPyConnection, sql: SqlFile) -> None:
    try:
        con.execute(f'create or replace view "{sql.name}" as {sql.text}')
    except duckdb.Error as exc:
        raise AcclabError(f"{sql.label}: {_first_line(exc)}") from None


def referenced_names(sql: str) -> set[str]:
    """Table names a user's query reads: DuckDB's own answer, or, where it cannot bind the
    query without the tables (joins with USING), every identifier token (a superset: creating
    a view too many costs nothing). The SQL files themselves declare their inputs."""
    try:
        return set(duckdb.get_table_names(sql, qualified=False))
    except duckdb.Error:
        pass
    try:
        tokens = duckdb.tokenize(sql)
    except duckdb.Error:
        return set()
    names = set()
    for i, (start, kind) in enumerate(tokens):
        if kind == duckdb.token_type.identifier:
            end = tokens[i + 1][0] if i + 1 < len(tokens) else len(sql)
            names.add(sql[start:end].strip().strip('"').lower())
    return names


def stored_run_ids(con: Any) -> list[str]:
    """Every run id of the catalog's store, before any selection (``where``, ``study``)."""
    raw = con.connection if isinstance(con, Catalog) else con
    return [r for (r,) in raw.execute("select run_id from _all_runs order by run_id").fetchall()]


def _first_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())
