"""The SQL files in ``queries/``, in layers (dbt's staging -> intermediate -> marts):

- ``staging/``: one file per event-log table, mapping the Parquet files onto a view
  (a template: ``{source}`` is the Parquet reader the catalog fills in);
- ``intermediate/``: views that other SQL builds on (vehicle_trips, run_travel_times,
  discharge_headways, safety_steps);
- ``final/``: the tables users and outputs read (throughput, headways, travel_times, ...);
- ``analyses/``: SQL that is not a catalog view (``compare.sql`` reads a table that
  ``pipeline.analysis.compare`` registers);
- ``tables/`` and ``figures/``: the queries the Python stages run themselves (the layouts of
  the study tables and reports, the rows a figure or the viewer draws), each run by name with
  :func:`run_query`; their parameters are DuckDB variables (``getvariable('run_ids')``, cast
  to their type, so that the file binds without them), never text pasted into SQL;
- ``tests/``: data tests in the dbt sense (singular tests): each returns the rows that break
  one rule, so an empty answer is a pass.

The layer is the folder, not the name: the view of ``final/throughput.sql`` is
``throughput`` and names are unique over every layer. Every file is read by
:func:`read_sql_file` and starts with a header comment (``-- name: summary``, then
``-- inputs:``, ``-- grain:``, ``-- units:``, ``-- outputs:``, optionally ``-- tunables:``,
``-- materialized:`` and ``-- notes:``). ``-- inputs:`` DECLARES what the file reads: a list of
names separated by commas or semicolons, each optionally followed by a parenthesized remark
(``events (kind = 'detector'), runs``). :func:`load_queries` checks, when it loads the
folder, that

- every declared input of a view is another view or a table of the catalog
  (:data:`CATALOG_TABLES`), and that the declared inputs form no cycle;
- the tables the body reads (DuckDB's own parser, ``json_serialize_sql``: a syntax error is
  an error naming the file) are exactly the declared ones, so headers cannot rot;

each failure is an :class:`~pipeline.errors.AcclabError` naming the file. Views are created
in the order the declared inputs give (:meth:`Queries.closure`), never by retrying.

Tunables are DuckDB variables read with ``coalesce(getvariable('name'), default)``;
:func:`run_sql` sets them for one query and restores what the connection held before.

``-- materialized: per connection`` (views only) asks a catalog connection
(``pipeline.sql.catalog``) to compute the view once, into an in-memory temporary table that
the view then reads, instead of deriving it again in every query that reads it (an
intermediate view that many measures read, over a big log). The table is computed again
when a tunable that the file or its inputs read (:meth:`Queries.variables`) has changed
since; a plain connection over tables (``connect_tables``) keeps it an ordinary view. The
rows are the same either way.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

import duckdb
import pyarrow as pa

from pipeline.errors import AcclabError

LAYERS = ("staging", "intermediate", "final", "analyses", "tables", "figures", "tests")
VIEW_LAYERS = ("intermediate", "final")  # the layers whose files are catalog views
QUERY_LAYERS = ("tables", "figures")  # the queries Python runs by name (run_query)
HEADER_FIELDS = ("inputs", "grain", "units", "outputs")  # required in every file
MATERIALIZED = "per connection"  # the one value of ``-- materialized:`` (views only)
BASE_TABLE_ORDER = ("steps", "events", "links")  # the event-log tables (Parquet)
BASE_TABLES = frozenset(BASE_TABLE_ORDER)
# every table a catalog has besides the views of the SQL files (pipeline.sql.catalog)
CATALOG_TABLES = BASE_TABLES | {"runs", "batches", "study_batches", "sweep_batches"}

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_FIELD = re.compile(r"^(inputs|grain|units|outputs|tunables|materialized|notes?):\s*(.*)$")
_GETVARIABLE = re.compile(r"getvariable\(\s*'([A-Za-z_][A-Za-z0-9_]*)'\s*\)", re.IGNORECASE)


@dataclass(frozen=True)
class SqlFile:
    """One SQL file: its name (the view's), layer, header and declared inputs."""

    name: str
    layer: str
    text: str
    header: dict[str, str] = field(compare=False)
    inputs: tuple[str, ...]

    @property
    def label(self) -> str:
        """How errors name the file: ``queries/final/throughput.sql``."""
        return f"queries/{self.layer}/{self.name}.sql"

    @property
    def is_view(self) -> bool:
        return self.layer in VIEW_LAYERS

    @property
    def materialized(self) -> bool:
        """Whether a catalog computes the view once per connection (``-- materialized:``)."""
        return self.header.get("materialized") == MATERIALIZED

    @property
    def variables(self) -> frozenset[str]:
        """The DuckDB variables the file's own text reads (``getvariable('name')``)."""
        return frozenset(m.lower() for m in _GETVARIABLE.findall(self.text))


def read_sql_file(path: Traversable | Path, layer: str) -> SqlFile:
    """THE reader of every SQL file: its text, header fields and declared inputs (a header
    that lacks a field, or an inputs list that is not names, is an error naming the file)."""
    name = path.name.removesuffix(".sql")
    label = f"queries/{layer}/{path.name}"
    text = path.read_text()
    header = parse_header(text)
    missing = [f for f in HEADER_FIELDS if f not in header]
    if missing:
        raise AcclabError(f"{label}: the header has no -- {missing[0]}: line")
    inputs = () if layer == "staging" else _parse_inputs(header["inputs"], label)
    if "materialized" in header:
        if layer not in VIEW_LAYERS:
            raise AcclabError(f"{label}: only a view (intermediate, final) can be materialized")
        if header["materialized"] != MATERIALIZED:
            raise AcclabError(
                f"{label}: -- materialized: takes {MATERIALIZED!r}, not {header['materialized']!r}"
            )
    return SqlFile(name, layer, text, header, inputs)


def parse_header(text: str) -> dict[str, str]:
    """The header comment as {field: text}: ``summary`` (the first line after ``name:``),
    inputs, grain, units, outputs, tunables, materialized, notes. Continuation lines (``--``
    and at least two spaces) are joined to their field; an unindented line of prose after
    the fields is a note."""
    header: dict[str, str] = {}
    key = "summary"
    for line in text.splitlines():
        if not line.startswith("--"):
            break
        body = line[2:].strip()
        m = _FIELD.match(body)
        if m:
            key, body = m.group(1), m.group(2)
            key = "notes" if key == "note" else key
        elif key == "summary" and ":" in body and "summary" not in header:
            body = body.split(":", 1)[1].strip()
        elif key != "summary" and body and not line.startswith("--  "):
            key = "notes"  # prose after the fields (a continuation line is indented)
        header[key] = (header.get(key, "") + " " + body).strip()
    return header


def _parse_inputs(text: str, label: str) -> tuple[str, ...]:
    """``a (remark), b; c`` -> (a, b, c): remarks in parentheses are dropped, every other item
    must be one name."""
    items, depth, current = [], 0, []
    for char in text:
        if char == "(":
            depth += 1
        elif char == ")":
            depth -= 1
            if depth < 0:
                raise AcclabError(f"{label}: the -- inputs: header closes a ')' it never opened")
        elif depth == 0 and char in ",;":
            items.append("".join(current))
            current = []
        elif depth == 0:
            current.append(char)
    items.append("".join(current))
    if depth != 0:
        raise AcclabError(f"{label}: the -- inputs: header leaves a '(' open")
    names = []
    for item in (i.strip() for i in items):
        if not _NAME.match(item):
            raise AcclabError(
                f"{label}: the -- inputs: header must list names (remarks in parentheses), "
                f"not {item!r}"
            )
        names.append(item.lower())
    return tuple(dict.fromkeys(names))


def body_tables(sql: str, label: str) -> frozenset[str]:
    """The tables a query reads (its FROM and JOIN names less its CTEs), from DuckDB's parser
    without binding; a syntax error is an AcclabError naming ``label``. A CTE named like a
    table hides that table everywhere in the file (the files never do this)."""
    return _bodies_tables({label: sql})[label]


def _bodies_tables(sql_by_label: dict[str, str]) -> dict[str, frozenset[str]]:
    """:func:`body_tables` of many files in one query on a connection of its own (never a
    user's): one parse of a folder costs ~0.1 s, one connection per file would be 1 s."""
    labels = list(sql_by_label)
    with duckdb.connect(":memory:") as con:
        rows = con.execute(
            "select i, json_serialize_sql(s) from unnest(?) with ordinality as t(s, i)",
            [list(sql_by_label.values())],
        ).fetchall()
    out: dict[str, frozenset[str]] = {}
    for i, text in sorted(rows):
        out[labels[i - 1]] = _tables_of(text, labels[i - 1])
    return out


# In DuckDB's JSON form of a statement a table reference is {"type":"BASE_TABLE", ...,
# "table_name":"events", ...} ("table_name" is a key of table references only) and a CTE is an
# entry {"key":"name","value":{"aliases":...}} of a "cte_map". Scanning the text for these is
# ~10x faster than walking the parsed tree (56 000 nodes for queries/);
# tests/pipeline/sql/test_loader.py checks it against a full walk for every file.
_TABLE_REF = re.compile(r'"type":"BASE_TABLE",.*?"table_name":"((?:[^"\\]|\\.)*)"')
_CTE_KEY = re.compile(r'\{"key":"((?:[^"\\]|\\.)*)","value":\{"aliases"')


def _tables_of(serialized: str, label: str) -> frozenset[str]:
    if serialized.startswith('{"error":true'):
        tree = json.loads(serialized)
        raise AcclabError(f"{label}: {tree.get('error_message', 'cannot parse the SQL')}")
    found = {json.loads(f'"{m}"').lower() for m in _TABLE_REF.findall(serialized)}
    ctes = {json.loads(f'"{m}"').lower() for m in _CTE_KEY.findall(serialized)}
    return frozenset(found - ctes)


@dataclass(frozen=True)
class Queries:
    """Every SQL file of one ``queries`` folder, checked (see the module docstring)."""

    staging: dict[str, SqlFile]
    views: dict[str, SqlFile]  # intermediate and final, by view name
    analyses: dict[str, SqlFile]
    tests: dict[str, SqlFile]
    order: tuple[str, ...]  # the views, each after the views it declares as inputs
    stage_queries: dict[str, SqlFile] = field(default_factory=dict)  # tables/, figures/

    def files(self) -> list[SqlFile]:
        return [*self.staging.values(), *self.views.values(), *self.analyses.values(),
                *self.stage_queries.values(), *self.tests.values()]  # fmt: skip

    def query(self, name: str) -> SqlFile:
        """A file of ``queries/tables`` or ``queries/figures`` by name."""
        found = self.stage_queries.get(name)
        if found is None:
            raise AcclabError(f"no query {name!r} in queries/tables or queries/figures")
        return found

    def get(self, name: str) -> SqlFile:
        """A view or analysis by name (what ``acclab analyze metric NAME`` takes)."""
        found = self.views.get(name) or self.analyses.get(name)
        if found is None:
            known = ", ".join(sorted([*self.views, *self.analyses]))
            raise AcclabError(f"unknown metric {name!r} (known: {known})")
        return found

    def closure(self, names: Sequence[str]) -> list[str]:
        """The views ``names`` need (themselves and their declared inputs, transitively), in
        creation order."""
        needed: set[str] = set()
        todo = [n for n in names if n in self.views]
        while todo:
            name = todo.pop()
            if name not in needed:
                needed.add(name)
                todo.extend(i for i in self.views[name].inputs if i in self.views)
        return [n for n in self.order if n in needed]

    def variables(self, name: str) -> tuple[str, ...]:
        """The DuckDB variables a view reads, itself or through the views it reads (sorted):
        what a materialized view's rows depend on besides the store."""
        return tuple(sorted({v for n in self.closure([name]) for v in self.views[n].variables}))

    def base_tables(self, names: Sequence[str]) -> frozenset[str]:
        """The event-log tables (steps, events, links) that the views ``names`` read."""
        return frozenset(
            i for n in self.closure(names) for i in self.views[n].inputs if i in BASE_TABLES
        )


def load_queries(root: Traversable | Path | None = None) -> Queries:
    """Read and check every SQL file under ``root`` (default: the installed ``queries``
    package, read once per process); tests pass a temporary folder."""
    if root is None:
        return _default_queries()
    return _load(root)


@cache
def _default_queries() -> Queries:
    return _load(resources.files("queries"))


def _load(root: Traversable | Path) -> Queries:
    by_layer: dict[str, dict[str, SqlFile]] = {layer: {} for layer in LAYERS}
    seen: dict[str, str] = {}
    for layer in LAYERS:
        folder = root / layer
        if not folder.is_dir():
            continue
        for path in sorted(folder.iterdir(), key=lambda p: p.name):
            if not path.name.endswith(".sql"):
                continue
            sql = read_sql_file(path, layer)
            if layer != "staging":
                if sql.name in seen or sql.name in CATALOG_TABLES:
                    other = seen.get(sql.name, "a catalog table")
                    raise AcclabError(f"{sql.label}: the name {sql.name!r} is taken ({other})")
                seen[sql.name] = sql.label
            by_layer[layer][sql.name] = sql
    views = {**by_layer["intermediate"], **by_layer["final"]}
    stage_queries = {name: sql for layer in QUERY_LAYERS for name, sql in by_layer[layer].items()}
    for sql in (*views.values(), *stage_queries.values(), *by_layer["tests"].values()):
        for name in sql.inputs:
            if name not in views and name not in CATALOG_TABLES:
                raise AcclabError(
                    f"{sql.label}: declared input {name!r} is neither a view of queries/ nor "
                    f"a catalog table ({', '.join(sorted(CATALOG_TABLES))})"
                )
    checked = (*views.values(), *by_layer["analyses"].values(), *stage_queries.values(),
               *by_layer["tests"].values())  # fmt: skip
    texts = {sql.label: sql.text for sql in checked}
    for sql in by_layer["staging"].values():  # syntax only: a staging file is a template
        texts[sql.label] = sql.text.replace("{source}", "_source")
    read_by = _bodies_tables(texts)
    for sql in checked:
        read = read_by[sql.label]
        undeclared = sorted(read - set(sql.inputs))
        if undeclared:
            raise AcclabError(
                f"{sql.label}: reads {', '.join(undeclared)} but its -- inputs: header does "
                "not declare it"
            )
        unread = sorted(set(sql.inputs) - read)
        if unread:
            raise AcclabError(
                f"{sql.label}: its -- inputs: header declares {', '.join(unread)}, which the "
                "SQL does not read"
            )
    return Queries(
        staging=by_layer["staging"],
        views=views,
        analyses=by_layer["analyses"],
        tests=by_layer["tests"],
        order=_order(views),
        stage_queries=stage_queries,
    )


def _order(views: dict[str, SqlFile]) -> tuple[str, ...]:
    """Depth-first order over the declared inputs; a cycle is an error naming a file on it."""
    order: list[str] = []
    state: dict[str, int] = {}  # 1 visiting, 2 done

    def visit(name: str, path: tuple[str, ...]) -> None:
        if state.get(name) == 2:
            return
        if state.get(name) == 1:
            cycle = " -> ".join((*path[path.index(name) :], name))
            raise AcclabError(f"{views[name].label}: views read each other ({cycle})")
        state[name] = 1
        for dep in views[name].inputs:
            if dep in views:
                visit(dep, (*path, name))
        state[name] = 2
        order.append(name)

    for name in sorted(views):
        visit(name, ())
    return tuple(order)


# -- the API the rest of the package uses ---------------------------------------------------


def staging_sql(table: str, source: str) -> str:
    """The staging view of ``table`` over ``source`` (a Parquet reader or a registered table)."""
    return load_queries().staging[table].text.replace("{source}", source)


def metric_names() -> list[str]:
    """Every view and analysis (what ``acclab analyze metric`` accepts)."""
    queries = load_queries()
    return sorted([*queries.views, *queries.analyses])


def is_view(name: str) -> bool:
    """Whether a file is a catalog view (intermediate or final; analyses are not)."""
    return load_queries().get(name).is_view


def metric_sql(name: str) -> str:
    return load_queries().get(name).text


def metric_header(name: str) -> dict[str, str]:
    """The header comment of a file as {field: text} (inputs, grain, units, outputs, ...)."""
    return dict(load_queries().get(name).header)


VariableValue = bool | int | float | str | Sequence[str]


def _check_value(value: object) -> object:
    """A variable's value: a scalar, a list of strings, or a list of records (mappings of
    scalars: a small table a query file reads with ``unnest``, cast to its struct type)."""
    if isinstance(value, float) and value != value:
        raise AcclabError("a tunable cannot be NaN")
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    if isinstance(value, Sequence) and value and all(isinstance(v, Mapping) for v in value):
        return [{str(k): _check_value(x) for k, x in v.items()} for v in value]
    if isinstance(value, Sequence):
        return [str(v) for v in value]
    raise TypeError(f"unsupported tunable value {value!r}")


@contextmanager
def variables_set(
    con: duckdb.DuckDBPyConnection, variables: Mapping[str, object] | None
) -> Iterator[None]:
    """Set DuckDB variables for the duration of the block, then restore the values the
    connection held before (or reset them), so that no tunable leaks into the next query."""
    previous: dict[str, object] = {}
    done: list[str] = []
    try:
        for name, value in (variables or {}).items():
            if not _NAME.match(name):
                raise AcclabError(f"not a variable name: {name!r}")
            row = con.execute("select getvariable(?)", [name]).fetchone()
            if row is not None and row[0] is not None:
                previous[name] = row[0]
            done.append(name)
            con.execute(f"set variable {name} = ?", [_check_value(value)])
        yield
    finally:
        for name in done:
            if name in previous:
                con.execute(f"set variable {name} = ?", [previous[name]])
            else:
                con.execute(f"reset variable {name}")


def run_sql(
    con: duckdb.DuckDBPyConnection,
    sql: str,
    *,
    variables: Mapping[str, object] | None = None,
    params: dict[str, object] | list[object] | None = None,
) -> pa.Table:
    """Run one query; any DuckDB error becomes a one-line AcclabError.

    ``params`` are bound parameters (``$name`` or ``?``), never pasted into the text;
    ``variables`` are the files' tunables (``getvariable('name')``), set for this query and
    restored afterwards (:func:`variables_set`)."""
    from pipeline.sql.catalog import ensure_views

    with variables_set(con, variables):
        try:
            ensure_views(con, sql)
            if params is not None:
                return con.sql(sql, params=params).to_arrow_table()
            relation = con.sql(sql)
            if relation is None:  # a statement that returns no rows (SET, CREATE ...)
                return pa.table({})
            return relation.to_arrow_table()
        except duckdb.Error as exc:
            message = " ".join(str(exc).split())
            raise AcclabError(f"SQL error: {message}") from None


def run_metric(
    con: duckdb.DuckDBPyConnection, name: str, *, variables: Mapping[str, object] | None = None
) -> pa.Table:
    """The rows of one view or analysis file, with its tunables."""
    return run_sql(con, metric_sql(name), variables=variables)


def run_query(
    con: duckdb.DuckDBPyConnection, name: str, *, variables: Mapping[str, object] | None = None
) -> pa.Table:
    """The rows of one file of ``queries/tables`` or ``queries/figures`` (its parameters are
    ``variables``, set for this query and restored afterwards)."""
    return run_sql(con, load_queries().query(name).text, variables=variables)


def read_table(
    con: duckdb.DuckDBPyConnection,
    name: str,
    *,
    variables: Mapping[str, object] | None = None,
    run_ids: Sequence[str] | None = None,
) -> pa.Table:
    """Every row of one view or catalog table (``runs``, ``events``, ``penetration``, ...),
    optionally of the given runs only: the one place that turns a table's name into SQL (the
    name must be a known view or table, the run ids are bound, never pasted)."""
    queries = load_queries()
    if name not in queries.views and name not in queries.analyses and name not in CATALOG_TABLES:
        raise AcclabError(f"unknown table {name!r}")
    sql = f'select * from "{name}"'
    # a materialized view's table holds its rows unsorted: sort them as the file does
    view = queries.views.get(name)
    order = final_order(view.text) if view is not None and view.materialized else ""
    if run_ids is None:
        return run_sql(con, f"{sql} {order}", variables=variables)
    sql += f" where list_contains($run_ids, run_id) {order}"
    return run_sql(con, sql, variables=variables, params={"run_ids": [str(r) for r in run_ids]})


_FINAL_SORT = re.compile(r"(\bselect\s+\*\s+from\s+final)\s+(order\s+by\s+[^()]*)$", re.IGNORECASE)


def unsorted(text: str) -> str:
    """A SQL file's text without the ``order by`` of its last line, ``select * from final
    order by ...`` (the file contract): the same rows in no particular order."""
    out, count = _FINAL_SORT.subn(r"\1", text.rstrip().rstrip(";"))
    return out if count else text


def final_order(text: str) -> str:
    """The ``order by ...`` of a SQL file's last line ('' when it has none)."""
    found = _FINAL_SORT.search(text.rstrip().rstrip(";"))
    return found.group(2) if found else ""


def runs_matching(con: duckdb.DuckDBPyConnection, predicate: str) -> list[str]:
    """The sorted run ids of the ``runs`` rows a user's predicate selects (``model =
    'iidm'``; checked by the caller with ``pipeline.sql.sandbox.check_expression``)."""
    table = run_sql(con, f"select run_id from runs where ({predicate}) order by run_id")
    return [str(r) for r in table.column("run_id").to_pylist()]
