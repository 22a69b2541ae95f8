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

Ad hoc SQL (``acclab sql``, ``acclab.Store.connect()`` / ``.sql()``) gets :class:`Sandboxed`,
the only connection handed to a user: every statement passes :func:`check_query`, results come
back as Arrow tables or readers (never a DuckDB relation, whose ``write_csv`` would export),
and every query runs under :class:`Limits`: a time limit (default
``DEFAULT_TIMEOUT_S`` = 60 s; a timer thread calls ``interrupt()`` on the connection) and a
memory limit (default ``DEFAULT_MEMORY`` = 4 GB, DuckDB's ``memory_limit``, set before the
configuration is locked). Either ends the query with one line naming the limit and the
option that raises it (``--timeout S``, ``--memory SIZE``).
"""

from __future__ import annotations

import contextlib
import os
import re
import select
import signal
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import duckdb
import pyarrow as pa

from pipeline.errors import AcclabError

_GETVARIABLE_RE = re.compile(r"getvariable\(\s*'([A-Za-z_][A-Za-z0-9_]*)'\s*\)", re.IGNORECASE)
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# coalesce(getvariable('name'), <default>): the default's kind is the type the file expects
_DEFAULT_RE = re.compile(
    r"coalesce\(\s*getvariable\(\s*'([A-Za-z_][A-Za-z0-9_]*)'\s*\)\s*,\s*"
    r"('(?:[^']|'')*'|[-+]?[0-9][0-9.eE+-]*|true|false)\s*\)",
    re.IGNORECASE,
)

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


def lock_down(
    con: duckdb.DuckDBPyConnection,
    readable_dirs: Iterable[Path],
    *,
    memory_limit: str | None = None,
) -> None:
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
    if memory_limit is not None:
        con.execute("set memory_limit = ?", [check_memory(memory_limit)])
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


@cache
def variable_defaults() -> dict[str, tuple[str, str]]:
    """{variable: (expected kind: number, text or boolean; the default as written)} from
    every ``coalesce(getvariable('name'), default)`` of the SQL files."""
    from pipeline.sql.loader import load_queries

    queries = load_queries()
    out: dict[str, tuple[str, str]] = {}
    for sql in (*queries.views.values(), *queries.analyses.values()):
        for name, default in _DEFAULT_RE.findall(sql.text):
            low = default.lower()
            kind = "text" if default.startswith("'") else "boolean" if low in (
                "true", "false") else "number"  # fmt: skip
            out.setdefault(name, (kind, default))
    return out


def _fits(kind: str, value: object) -> bool:
    if kind == "number":
        return isinstance(value, int | float) and not isinstance(value, bool)
    if kind == "boolean":
        return isinstance(value, bool)
    return isinstance(value, str)


def check_variables(variables: dict[str, object] | None, metric: str | None = None) -> None:
    """Every ``--var`` name must be one that ``metric`` (or any metric) reads, and its value
    of the type the file expects (the kind of the file's default)."""
    allowed = variables_read_by(metric)
    for name, value in (variables or {}).items():
        if not _NAME_RE.match(name) or name not in allowed:
            where = f"metric {metric!r}" if metric else "any metric file"
            listed = ", ".join(sorted(allowed)) or "none"
            raise AcclabError(
                f"unknown variable {name!r}: {where} reads no such variable (known: {listed})"
            )
        kind, default = variable_defaults().get(name, ("", ""))
        if kind and not _fits(kind, value):
            raise AcclabError(f"--var {name} takes a {kind} (default {default}), not {value!r}")


# ---------------------------------------------------------------- limits of ad hoc SQL

DEFAULT_TIMEOUT_S = 60.0
_REINTERRUPT_S = 0.02  # how often a noted SIGINT or time limit interrupts again until obeyed
DEFAULT_MEMORY = "4GB"
_MEMORY_RE = re.compile(r"^\s*([0-9]+(?:\.[0-9]+)?)\s*(KB|MB|GB|TB|KiB|MiB|GiB|TiB)\s*$", re.I)


def check_memory(text: str) -> str:
    """A memory size such as ``4GB``, ``500MB`` or ``1.5GiB`` (DuckDB's units), else one line."""
    m = _MEMORY_RE.match(str(text))
    if not m or float(m.group(1)) <= 0:
        raise AcclabError(f"--memory takes a size such as 4GB or 500MB, not {text!r}")
    unit = m.group(2)
    unit = unit[0].upper() + unit[1:-1].lower() + "B" if len(unit) == 3 else unit.upper()
    return f"{m.group(1)}{unit}"


def check_timeout(timeout_s: float) -> float:
    if not timeout_s > 0 or timeout_s != timeout_s or timeout_s == float("inf"):
        raise AcclabError(f"--timeout takes a positive number of seconds, not {timeout_s!r}")
    return float(timeout_s)


@dataclass(frozen=True)
class Limits:
    """The limits of one ad hoc query: wall time (s) and DuckDB's memory limit."""

    timeout_s: float = DEFAULT_TIMEOUT_S
    memory: str = DEFAULT_MEMORY

    def __post_init__(self) -> None:
        object.__setattr__(self, "timeout_s", check_timeout(self.timeout_s))
        object.__setattr__(self, "memory", check_memory(self.memory))


class _Sigint:
    """SIGINT as seen through a wakeup pipe (``signal.set_wakeup_fd``): the C-level handler
    writes the signal's number into it the moment it arrives, even while the main thread is
    inside DuckDB, and Python's own handler (KeyboardInterrupt) stays as it is."""

    read_fd: int | None = None
    seen = False
    previous_fd = -1


def watch_sigint() -> None:
    """Start noting SIGINT (main thread only; the CLI does it for every command)."""
    if threading.current_thread() is not threading.main_thread() or _Sigint.read_fd is not None:
        return
    r, w = os.pipe()
    os.set_blocking(r, False)
    os.set_blocking(w, False)
    _Sigint.previous_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    _Sigint.read_fd, _Sigint.seen = r, False
    _Sigint.write_fd = w  # type: ignore[attr-defined]


def unwatch_sigint() -> None:
    if _Sigint.read_fd is None:
        return
    signal.set_wakeup_fd(_Sigint.previous_fd)
    os.close(_Sigint.read_fd)
    os.close(_Sigint.write_fd)  # type: ignore[attr-defined]
    _Sigint.read_fd, _Sigint.seen = None, False  # a later query in this process is not stopped


def sigint_seen() -> bool:
    """Whether SIGINT arrived since :func:`watch_sigint` (whatever it became on its way up:
    KeyboardInterrupt, DuckDB's interrupt, an error of code that wrapped it)."""
    if _Sigint.read_fd is not None:
        with contextlib.suppress(OSError):  # BlockingIOError: nothing arrived
            while data := os.read(_Sigint.read_fd, 512):
                _Sigint.seen = _Sigint.seen or signal.SIGINT in data
    return _Sigint.seen


@contextlib.contextmanager
def limited(con: duckdb.DuckDBPyConnection, limits: Limits) -> Iterator[None]:
    """Run the block under ``limits``: a watcher thread interrupts ``con`` after
    ``timeout_s``, or at once on SIGINT (DuckDB itself notices a SIGINT late while another
    thread runs); the interrupt of the time limit and DuckDB's out-of-memory error become one
    line, a SIGINT a KeyboardInterrupt (the CLI's guard answers it with exit 130)."""
    done = threading.Event()
    why: list[str] = []
    sigint_fd = _Sigint.read_fd
    # the block's end wakes the watcher at once (a select on the SIGINT pipe alone would
    # keep every query waiting for its timeout to pass)
    wake_r, wake_w = os.pipe() if sigint_fd is not None else (-1, -1)

    def watch() -> None:
        deadline = time.monotonic() + limits.timeout_s
        while not done.is_set():
            left = deadline - time.monotonic()
            if left <= 0:
                why.append("timeout")
                break
            if sigint_fd is None:
                done.wait(left)
                continue
            readable, _, _ = select.select([sigint_fd, wake_r], [], [], left)
            if sigint_fd in readable and sigint_seen():
                why.append("sigint")
                break
        # an interrupt that lands before DuckDB has started the statement is lost (DuckDB
        # clears it when a statement begins): keep interrupting until the block has ended
        while why and not done.is_set():
            con.interrupt()
            done.wait(_REINTERRUPT_S)

    watcher = threading.Thread(target=watch, name="acclab-sql-limits", daemon=True)
    watcher.start()
    try:
        yield
        if "sigint" in why or sigint_seen():  # the block finished although SIGINT came
            raise KeyboardInterrupt
    except Exception as exc:
        if "sigint" in why or sigint_seen():
            raise KeyboardInterrupt from None
        if "timeout" in why and _is_interrupt(exc):
            raise AcclabError(
                f"the query ran longer than its time limit of {limits.timeout_s:g} s and was "
                "stopped (--timeout S allows more)"
            ) from None
        if isinstance(exc, duckdb.OutOfMemoryException) or "Out of Memory Error" in str(exc):
            raise AcclabError(
                f"the query needs more than its memory limit of {limits.memory} and was "
                "stopped (--memory SIZE allows more)"
            ) from None
        raise
    finally:
        done.set()
        if wake_w >= 0:
            os.write(wake_w, b"x")
        watcher.join()
        if wake_w >= 0:
            os.close(wake_r)
            os.close(wake_w)


def _is_interrupt(exc: BaseException) -> bool:
    """DuckDB's answer to ``interrupt()``: InterruptException, or (duckdb 2.0, while an Arrow
    reader streams) a RuntimeError "Query interrupted"."""
    text = str(exc)
    return (
        isinstance(exc, duckdb.InterruptException)
        or "INTERRUPT Error" in text
        or "Query interrupted" in text
    )


class Result:
    """The rows of one sandboxed query, already fetched (an Arrow table)."""

    def __init__(self, table: pa.Table) -> None:
        self._table = table

    @property
    def columns(self) -> list[str]:
        return list(self._table.column_names)

    def arrow(self) -> pa.Table:
        return self._table

    fetch_arrow_table = to_arrow_table = arrow

    def pl(self) -> Any:
        import polars as pl

        return pl.from_arrow(self._table)

    def df(self) -> Any:
        return self._table.to_pandas()

    def fetchall(self) -> list[tuple[Any, ...]]:
        names = self._table.column_names
        return [tuple(row[n] for n in names) for row in self._table.to_pylist()]

    def fetchone(self) -> tuple[Any, ...] | None:
        rows = self._table.slice(0, 1).to_pylist()
        return tuple(rows[0].values()) if rows else None

    def __len__(self) -> int:
        return self._table.num_rows

    def __repr__(self) -> str:
        return f"<acclab sandboxed result: {self._table.num_rows} rows, columns {self.columns}>"


class Sandboxed:
    """The one connection ad hoc SQL runs on (``acclab sql``, ``acclab.Store.connect()``):
    a locked catalog (:func:`lock_down`) behind :func:`check_query` and :class:`Limits`.
    It hands out rows, never the DuckDB connection or a relation (both can write files)."""

    def __init__(self, catalog: Any, limits: Limits | None = None) -> None:
        raw = getattr(catalog, "connection", catalog)
        if not is_locked(raw):
            raise AcclabError("internal: a sandboxed connection needs a locked catalog")
        self.__catalog = catalog
        self.__raw = raw
        self.limits = limits or Limits()

    def __repr__(self) -> str:
        return f"<acclab sandboxed connection, limits {self.limits}>"

    def _prepare(self, query: str) -> None:
        from pipeline.sql.catalog import ensure_views

        check_query(self.__raw, query)
        try:
            ensure_views(self.__catalog, query)
        except duckdb.Error as exc:
            raise AcclabError(f"SQL error: {_one_line(exc)}") from None

    def sql(self, query: str, params: Any = None) -> Result:
        """One SELECT (``params``: bound ``?``/``$name`` values), fetched as a :class:`Result`."""
        with self._errors():
            self._prepare(query)
            with limited(self.__raw, self.limits):
                relation = self.__raw.sql(query, params=params)
                return Result(relation.to_arrow_table())

    query = execute = sql

    @contextlib.contextmanager
    def stream(self, query: str, batch_rows: int = 65536) -> Iterator[pa.RecordBatchReader]:
        """One SELECT as an Arrow reader; the limits hold until the block ends."""
        with self._errors():
            self._prepare(query)
            with limited(self.__raw, self.limits):
                yield self.__raw.sql(query).to_arrow_reader(batch_rows)

    @contextlib.contextmanager
    def _errors(self) -> Iterator[None]:
        try:
            yield
        except duckdb.Error as exc:
            if _is_interrupt(exc):
                raise  # limited() has named a time limit; else a SIGINT, the caller's
            raise AcclabError(f"SQL error: {_one_line(exc)}") from None

    def interrupt(self) -> None:
        self.__raw.interrupt()

    def close(self) -> None:
        self.__raw.close()
