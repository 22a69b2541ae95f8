"""Every query the product runs is a file under queries/ (so the loader checks what it reads
and tests/queries/test_contract.py what it returns): no string in the product's Python code
parses as SQL, except the few statements of the SQL layer itself listed in ALLOWED, each with
its reason. A string is SQL when it starts with an SQL keyword and DuckDB's parser accepts it
(``duckdb.extract_statements``, which parses without binding); an f-string is parsed with
every placeholder read as an identifier."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import duckdb
import pytest

ROOT = Path(__file__).resolve().parents[1]
# the product: every package a user installs, and the CLI. benchmarks/ (timing scripts over
# synthetic tables, not installed) and tests/ are not product code.
PRODUCT = ("acclab", "eventlog", "pipeline", "queries", "simulators", "cli.py")

_KEYWORD = re.compile(
    r"^\s*\(*\s*(select|with|from|create|copy|insert|update|delete|drop|alter|attach|detach|"
    r"install|load|pragma|set|reset|describe|summarize|explain|export|import|call|checkpoint|"
    r"vacuum|merge|pivot|unpivot|values|table)\b",
    re.IGNORECASE,
)

# (file, enclosing function or assigned name): why the statement cannot be a file of queries/
ALLOWED = {
    (
        "pipeline/sql/loader.py",
        "_bodies_tables",
    ): "the loader's own parse of the SQL files (json_serialize_sql), on its own connection",
    (
        "pipeline/sql/loader.py",
        "variables_set",
    ): "sets and restores the DuckDB variables that are the files' parameters",
    (
        "pipeline/sql/loader.py",
        "read_table",
    ): "the one place a view's or catalog table's NAME becomes SQL (the name is checked "
    "against the known views and tables; run ids are bound)",
    (
        "pipeline/sql/loader.py",
        "runs_matching",
    ): "a user's predicate on runs (--where, compare selections), checked by the sandbox",
    (
        "pipeline/sql/catalog.py",
        "open_catalog",
    ): "connection settings and the runs views over the store's selection (a user's --where)",
    ("pipeline/sql/catalog.py", "_new_connection"): "connection settings (no progress bar, "
    "ASOF joins as merges)",
    (
        "pipeline/sql/catalog.py",
        "_materialize",
    ): "creates the event-log views over the verified batches' Parquet files",
    (
        "pipeline/sql/catalog.py",
        "CONFIG_CONTEXT_MACRO",
    ): "the config_context macro the SQL files call (created with every catalog)",
    ("pipeline/sql/catalog.py", "ensure_views"): "lists the views already created",
    (
        "pipeline/sql/catalog.py",
        "_ensure_materialized",
    ): "computes a view whose header says '-- materialized: per connection' into its temp "
    "table (the file's own SQL without its final sort) and points the view at it",
    (
        "pipeline/sql/catalog.py",
        "stored_run_ids",
    ): "reads the catalog's internal view of every stored run (_all_runs)",
    ("pipeline/sql/sandbox.py", "lock_down"): "the sandbox's own settings",
    ("pipeline/sql/sandbox.py", "_LOCK_SETTINGS"): "the sandbox's own settings (no extensions, "
    "no temp files, no file access but the allowed directories, locked)",
    ("pipeline/sql/sandbox.py", "is_locked"): "reads whether the configuration is locked",
    (
        "pipeline/sql/sandbox.py",
        "check_expression",
    ): "binds a user's predicate alone to refuse what it must not do",
}


def _render(node: ast.JoinedStr) -> str:
    return "".join(
        v.value if isinstance(v, ast.Constant) and isinstance(v.value, str) else "x"
        for v in node.values
    )


def is_sql(text: str) -> bool:
    if not _KEYWORD.match(text):
        return False
    try:
        return len(duckdb.extract_statements(text)) > 0
    except duckdb.Error:
        return False


def sql_strings(source: str) -> list[tuple[str, int, str]]:
    """(enclosing function or assigned name, line, text) of every string that is SQL."""
    tree = ast.parse(source)
    found: list[tuple[str, int, str]] = []

    def visit(node: ast.AST, scope: str) -> None:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            scope = node.name
        elif isinstance(node, ast.Assign) and scope == "<module>":
            names = [t.id for t in node.targets if isinstance(t, ast.Name)]
            scope = names[0] if names else scope
        if isinstance(node, ast.JoinedStr):
            text = _render(node)
            if is_sql(text):
                found.append((scope, node.lineno, text))
            return  # its constant parts are not strings of their own
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and is_sql(node.value):
            found.append((scope, node.lineno, node.value))
        for child in ast.iter_child_nodes(node):
            visit(child, scope)

    visit(tree, "<module>")
    return found


def _product_files() -> list[Path]:
    out: list[Path] = []
    for name in PRODUCT:
        path = ROOT / name
        out.extend([path] if path.is_file() else sorted(path.rglob("*.py")))
    return out


def test_the_checker_finds_sql_and_ignores_prose():
    source = '''
def f(con, name):
    """Select the runs of a study and create the views."""
    con.execute("select run_id from runs where share > 0")
    con.sql(f"select * from {name} order by 1")
    return "set the variable first"

CREATE = """
create or replace view x as select 1
"""
'''
    found = [(scope, line) for scope, line, _ in sql_strings(source)]
    assert found == [("f", 4), ("f", 5), ("CREATE", 8)]


def test_no_sql_in_python_strings_outside_the_sql_layer():
    offending, used = [], set()
    for path in _product_files():
        rel = path.relative_to(ROOT).as_posix()
        for scope, line, text in sql_strings(path.read_text()):
            if (rel, scope) in ALLOWED:
                used.add((rel, scope))
                continue
            first = " ".join(text.split())[:60]
            offending.append(f"{rel}:{line} ({scope}): {first}")
    assert not offending, "SQL in Python strings (make it a file of queries/):\n" + "\n".join(
        offending
    )
    assert used == set(ALLOWED), f"allowed but no longer there: {set(ALLOWED) - used}"


@pytest.mark.parametrize("reason", ALLOWED.values())
def test_every_allowed_statement_says_why(reason):
    assert len(reason) > 20
