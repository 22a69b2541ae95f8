"""The SQL sandbox: user SQL reads the store and writes nowhere.

Every piece of SQL a user types (``acclab sql``, ``--where``, ``--a``/``--b``, ``--var``)
runs on a catalog connection that :func:`lock_down` has closed, after a check of its shape:

* :func:`lock_down` sets, then locks, DuckDB's own guards (verified against duckdb 2.0.1):
  ``allowed_directories`` (the store), ``enable_external_access = false`` (no file or
  network outside those directories: ``read_csv('/etc/passwd')``, ``ATTACH``, ``COPY ... TO
  'x.csv'``, ``INSTALL`` and ``LOAD`` all fail), ``autoinstall_known_extensions`` and
  ``autoload_known_extensions = false``, ``temp_directory = ''`` (no spill files: a query
  that does not fit in memory fails instead of writing ``.tmp/`` into the current
  directory), then ``lock_configuration = true`` so that no statement can undo any of it.
* The allowed directories stay *writable* to DuckDB (``COPY (...) TO '<store>/x.parquet'``
  succeeds on a locked connection), so the second guard is the statement type:
  :func:`check_query` accepts exactly one statement of SELECT type (``WITH``, ``FROM``,
  ``VALUES``, ``DESCRIBE``, ``SUMMARIZE``, ``SHOW`` parse as SELECT); COPY, ATTACH, CREATE,
  INSERT, PRAGMA, SET, EXPLAIN (``EXPLAIN ANALYZE COPY`` would run the copy) and the rest are
  refused before anything runs.
* :func:`check_expression` accepts one SQL expression (a ``--where``), which the catalog
  pastes into ``select * from _all_runs where <text>``: no ``;``, no comments (which can
  hide the rest of a statement), parentheses that balance and never close more than they
  opened (``1=1); COPY ...; select (1`` is refused), and the result parses as exactly one
  SELECT statement.
* :func:`check_variables` accepts only the variable names some metric file reads with
  ``getvariable('name')``: the name is pasted into ``set variable <name> = ?``.

Export is acclab's job (``acclab sql ... --out FILE``, see pipeline.outputs.files), never DuckDB's.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from functools import cache
from pathlib import Path
from typing import Any

import duckdb

from pipeline.errors import AcclabError

_GETVARIABLE_RE = re.compile(r"getvariable\(\s*'([A-Za-z_][A-Za-z0-9_]*)'\s*\)", re.IGNORECASE)
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

#: the settings of :func:`lock_down`, in the order they are applied
_LOCK_SETTINGS = (
    "set autoinstall_known_extensions = false",
    "set autoload_known_extensions = false",
    "set temp_directory = ''",
    "set enable_external_access = false",
    "set lock_configuration = true",
)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def is_locked(con: duckdb.DuckDBPyConnection) -> bool:
    """True when ``lock_configuration`` is on (lock_down already ran on ``con``)."""
    rows = con.sql("select current_setting('lock_configuration')").fetchall()
    return bool(rows and str(rows[0][0]).lower() in ("true", "1"))


def lock_down(con: duckdb.DuckDBPyConnection, readable_dirs: Iterable[Path]) -> None:
    """Close ``con`` to everything but reading files under ``readable_dirs``.

    Idempotent: a connection already locked is left as it is (its allowed directories were
    fixed by the first call). Call it once the connection's views exist or before: views are
    bound again at every query, so they keep reading the store through the allowed
    directories.
    """
    if is_locked(con):
        return
    dirs = [str(Path(d).resolve()).rstrip("/") + "/" for d in readable_dirs]
    con.execute("set allowed_directories = ?", [dirs])
    for statement in _LOCK_SETTINGS:
        con.execute(statement)


def _statements(con: duckdb.DuckDBPyConnection | None, sql: str) -> list[Any]:
    try:
        return (con or duckdb.connect(":memory:")).extract_statements(sql)
    except duckdb.Error as exc:
        raise AcclabError(f"SQL error: {_one_line(exc)}") from None


def check_query(con: duckdb.DuckDBPyConnection | None, sql: str) -> str:
    """``sql`` if it is exactly one statement of SELECT type; else one-line AcclabError."""
    if not sql.strip():
        raise AcclabError("the query is empty")
    statements = _statements(con, sql)
    if len(statements) != 1:
        raise AcclabError(
            f"one SELECT statement at a time, not {len(statements)} statements "
            "(export with --out FILE, not COPY)"
        )
    kind = statements[0].type
    if kind != duckdb.StatementType.SELECT:
        raise AcclabError(
            f"only SELECT queries run here, not {kind.name} "
            "(the store is read-only; export with --out FILE.parquet|.csv|.json)"
        )
    return sql


def _tokens(text: str) -> list[tuple[str, Any]]:
    """(token text, token type) pairs from DuckDB's own tokenizer."""
    found = duckdb.tokenize(text)
    spans = []
    for i, (start, kind) in enumerate(found):
        end = found[i + 1][0] if i + 1 < len(found) else len(text)
        spans.append((text[start:end].strip(), kind))
    return spans


def check_expression(text: str, option: str = "--where") -> str:
    """``text`` if it is one SQL expression (a run selection); else one-line AcclabError."""
    if not text.strip():
        raise AcclabError(f"{option} is empty")
    depth = 0
    for token, kind in _tokens(text):
        if kind == duckdb.token_type.comment:
            raise AcclabError(f"{option} takes one SQL expression, without comments")
        if kind != duckdb.token_type.operator:
            continue
        if ";" in token:
            raise AcclabError(f"{option} takes one SQL expression, not statements (found ';')")
        depth += token.count("(") - token.count(")")
        if depth < 0:
            raise AcclabError(f"{option} takes one SQL expression: a ')' closes nothing")
    if depth != 0:
        raise AcclabError(f"{option} takes one SQL expression: unbalanced parentheses")
    try:
        statements = _statements(None, f"select 1 where ({text})")
    except AcclabError as exc:
        raise AcclabError(f"{option} is not one SQL expression: {exc}") from None
    if len(statements) != 1 or statements[0].type != duckdb.StatementType.SELECT:
        raise AcclabError(f"{option} takes one SQL expression")
    return text


@cache
def metric_variables() -> dict[str, frozenset[str]]:
    """{view or analysis name: the variable names its file reads with getvariable('name')}."""
    from pipeline.sql.loader import load_queries

    queries = load_queries()
    return {
        sql.name: frozenset(_GETVARIABLE_RE.findall(sql.text))
        for sql in (*queries.views.values(), *queries.analyses.values())
    }


def _metric_uses() -> dict[str, frozenset[str]]:
    """{name: the views its file declares as inputs} (checked against its SQL at load)."""
    from pipeline.sql.loader import load_queries

    queries = load_queries()
    return {
        sql.name: frozenset(i for i in sql.inputs if i in queries.views)
        for sql in (*queries.views.values(), *queries.analyses.values())
    }


def variables_read_by(metric: str | None) -> frozenset[str]:
    """The variables ``metric`` reads, its own and those of the metrics it builds on;
    every metric's variables when ``metric`` is None (``acclab sql``)."""
    known = metric_variables()
    if metric is None:
        return frozenset().union(*known.values())
    seen, todo, names = set(), [metric], set()
    while todo:
        name = todo.pop()
        if name in seen or name not in known:
            continue
        seen.add(name)
        names |= known[name]
        todo.extend(_metric_uses().get(name, ()))
    return frozenset(names)


def check_variables(variables: dict[str, object] | None, metric: str | None = None) -> None:
    """Every ``--var`` name must be one that ``metric`` (or any metric) reads."""
    allowed = variables_read_by(metric)
    for name in variables or {}:
        if not _NAME_RE.match(name) or name not in allowed:
            where = f"metric {metric!r}" if metric else "any metric file"
            listed = ", ".join(sorted(allowed)) or "none"
            raise AcclabError(
                f"unknown variable {name!r}: {where} reads no such variable (known: {listed})"
            )
