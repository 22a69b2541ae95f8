"""One DuckDB connection with the views ``runs``, ``steps``, ``events``, ``links``.

``sweep_batches`` (sweep_id, batch_id) lists which batches every sweep asked for.

The views read the Parquet files of every complete batch in the store (see
``pipeline.store``) through the staging SQL in ``queries/staging``; a table no batch has
yet (``links`` before any macro run) is an empty view with the right columns. The
connection sees the store as it was when it was opened.

Every metric file in ``queries/metrics`` is also a view of its own name.

``where`` restricts every view to a selection of runs: an SQL predicate on the columns of
``runs`` (for example ``model = 'iidm' and experiment = 'red_light'``), so that every metric
query can be run over a selection without changing the query.
"""

from __future__ import annotations

from pathlib import Path

import duckdb
import pyarrow as pa

from pipeline.errors import AcclabError
from pipeline.queries import metric_names, metric_sql, staging_sql
from pipeline.sandbox import lock_down
from pipeline.store import complete_batches, require_data_dir, store_root, sweep_batches
from simulators.schema import LINKS_SCHEMA, RUNS_SCHEMA, events_schema, steps_schema

_EMPTY = {
    "runs": RUNS_SCHEMA,
    "steps": steps_schema(),
    "events": events_schema(),
    "links": LINKS_SCHEMA,
}


def open_catalog(
    data_dir: Path,
    *,
    where: str | None = None,
    threads: int | None = None,
    metric_views: bool = True,
) -> duckdb.DuckDBPyConnection:
    """A fresh in-memory DuckDB connection with the four views over ``data_dir``'s store."""
    require_data_dir(data_dir)
    con = duckdb.connect(":memory:")
    con.execute("set enable_progress_bar = false")  # it would write into our tables
    if threads:
        con.execute(f"set threads = {int(threads)}")
    lock_down(con, [store_root(data_dir)])  # pipeline.sandbox: reads the store, writes nowhere
    batches = complete_batches(data_dir)
    for table, schema in _EMPTY.items():
        files = [str(b / f"{table}.parquet") for b in batches if (b / f"{table}.parquet").is_file()]
        if files:
            listed = ", ".join("'" + f.replace("'", "''") + "'" for f in files)
            source = f"read_parquet([{listed}], union_by_name = true)"
        else:
            source = f"_empty_{table}"
            con.register(source, pa.Table.from_batches([], schema=schema))
        con.execute(f"create view _all_{table} as {staging_sql(table, source)}")
    pairs = sweep_batches(data_dir)
    con.register(
        "sweep_batches",
        pa.table(
            {"sweep_id": [p[0] for p in pairs], "batch_id": [p[1] for p in pairs]},
            schema=pa.schema([("sweep_id", pa.string()), ("batch_id", pa.string())]),
        ),
    )
    # the public views: the selected runs, and the rows of those runs
    selection = f" where {where}" if where else ""
    try:
        con.execute(f"create view runs as select * from _all_runs{selection}")
        con.execute("select count(*) from runs").fetchone()
    except duckdb.Error as exc:
        raise AcclabError(f"bad run selection {where!r}: {_first_line(exc)}") from None
    for table in ("steps", "events", "links"):
        rows = " where run_id in (select run_id from runs)" if where else ""
        con.execute(f"create view {table} as select * from _all_{table}{rows}")
    if metric_views:
        create_metric_views(con)
    return con


def create_metric_views(con: duckdb.DuckDBPyConnection) -> None:
    """Every metric file as a view of its own name, so metrics can build on each other
    (``penetration`` reads ``throughput``) and users can ``select * from headways``.
    A metric that builds on another is created once that one exists."""
    pending = [n for n in metric_names() if n not in _EMPTY]
    while pending:
        failed = []
        for name in pending:
            try:
                con.execute(f'create view "{name}" as {metric_sql(name)}')
            except duckdb.Error:
                failed.append(name)
        if len(failed) == len(pending):
            return  # the rest depend on something missing; they stay file-only
        pending = failed


def _first_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())
