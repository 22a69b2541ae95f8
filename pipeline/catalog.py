"""One DuckDB connection with the views ``runs``, ``steps``, ``events``, ``links``.

The views read the Parquet files of every complete batch in the store (see
``pipeline.store``) through the staging SQL in ``queries/staging``; a table no batch has
yet (``links`` before any macro run) is an empty view with the right columns. The
connection sees the store as it was when it was opened.

``where`` restricts every view to a selection of runs: an SQL predicate on the columns of
``runs`` (for example ``model = 'iidm' and experiment = 'red_light'``), so that every metric
query can be run over a selection without changing the query.
"""

from __future__ import annotations

from pathlib import Path

import duckdb
import pyarrow as pa

from pipeline.errors import AcclabError
from pipeline.queries import staging_sql
from pipeline.store import complete_batches, require_data_dir
from simulators.schema import LINKS_SCHEMA, RUNS_SCHEMA, events_schema, steps_schema

_EMPTY = {
    "runs": RUNS_SCHEMA,
    "steps": steps_schema(),
    "events": events_schema(),
    "links": LINKS_SCHEMA,
}


def open_catalog(
    data_dir: Path, *, where: str | None = None, threads: int | None = None
) -> duckdb.DuckDBPyConnection:
    """A fresh in-memory DuckDB connection with the four views over ``data_dir``'s store."""
    require_data_dir(data_dir)
    con = duckdb.connect(":memory:")
    if threads:
        con.execute(f"set threads = {int(threads)}")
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
    return con


def _first_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())
