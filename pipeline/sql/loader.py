"""The SQL files in ``queries/``: staging views and one file per metric.

Every metric file starts with a header comment (``-- name: ...``, ``-- inputs:``,
``-- grain:``, ``-- units:``, ``-- outputs:``) and is a single SELECT over the catalog's views.
Tunables are DuckDB variables read with ``coalesce(getvariable('name'), default)``.
"""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import duckdb
import pyarrow as pa

from pipeline.errors import AcclabError

_ROOT = resources.files("queries")


def staging_sql(table: str, source: str) -> str:
    return (_ROOT / "staging" / f"{table}.sql").read_text().replace("{source}", source)


def metric_names() -> list[str]:
    return sorted(p.name[:-4] for p in (_ROOT / "metrics").iterdir() if p.name.endswith(".sql"))


def is_view(name: str) -> bool:
    """Whether a metric file is a catalog view (a header line ``-- view: no`` says not)."""
    for line in metric_sql(name).splitlines():
        if not line.startswith("--"):
            break
        if line.replace(" ", "").startswith("--view:no"):
            return False
    return True


def metric_sql(name: str) -> str:
    path = _ROOT / "metrics" / f"{name}.sql"
    if not path.is_file():
        known = ", ".join(metric_names())
        raise AcclabError(f"unknown metric {name!r} (known: {known})")
    return path.read_text()


def metric_header(name: str) -> dict[str, str]:
    """The header comment of a metric file as {field: text} (inputs, grain, units, outputs)."""
    header: dict[str, str] = {}
    key = "summary"
    for line in metric_sql(name).splitlines():
        if not line.startswith("--"):
            break
        text = line[2:].strip()
        m = re.match(r"^(inputs|grain|units|outputs|notes?):\s*(.*)$", text)
        if m:
            key, text = m.group(1), m.group(2)
        elif key == "summary" and ":" in text and "summary" not in header:
            text = text.split(":", 1)[1].strip()
        header[key] = (header.get(key, "") + " " + text).strip()
    return header


def run_sql(
    con: duckdb.DuckDBPyConnection,
    sql: str,
    *,
    variables: dict[str, object] | None = None,
    params: dict[str, object] | list[object] | None = None,
) -> pa.Table:
    """Run one query; any DuckDB error becomes a one-line AcclabError.

    ``params`` are bound parameters (``$name`` or ``?``), never pasted into the text;
    ``variables`` are the metric files' tunables (``getvariable('name')``), set for this
    query and reset afterwards so that they do not leak into the next one."""
    from pipeline.sql.catalog import ensure_views

    try:
        ensure_views(con, sql)
        for name, value in (variables or {}).items():
            con.execute(f"set variable {name} = ?", [value])
        if params is not None:
            return con.sql(sql, params=params).to_arrow_table()
        relation = con.sql(sql)
        if relation is None:  # a statement that returns no rows (SET, CREATE ...)
            return pa.table({})
        return relation.to_arrow_table()
    except duckdb.Error as exc:
        message = " ".join(str(exc).split())
        raise AcclabError(f"SQL error: {message}") from None
    finally:
        for name in variables or {}:
            con.execute(f"reset variable {name}")


def run_metric(
    con: duckdb.DuckDBPyConnection, name: str, *, variables: dict[str, object] | None = None
) -> pa.Table:
    return run_sql(con, metric_sql(name), variables=variables)


def sql_file(path: Path) -> str:
    if not path.is_file():
        raise AcclabError(f"SQL file {path} does not exist")
    return path.read_text()
