"""pipeline.sql.loader: one reader of every SQL file, views in declared-input order, and every
way a folder of SQL files can be wrong is an error naming the file (a temporary folder)."""

from __future__ import annotations

import re
from pathlib import Path

import duckdb
import pyarrow as pa
import pytest

from eventlog.schema import RUNS_SCHEMA, events_schema
from pipeline.errors import AcclabError
from pipeline.sql.catalog import conform_runs, connect_tables, create_metric_views, ensure_views
from pipeline.sql.loader import load_queries, run_sql

HEADER = "-- {name}: a test file\n-- inputs: {inputs}\n-- grain: row\n-- units: none\n"


def _write(root: Path, layer: str, name: str, inputs: str, body: str, outputs: str = "n") -> None:
    folder = root / layer
    folder.mkdir(parents=True, exist_ok=True)
    text = HEADER.format(name=name, inputs=inputs) + f"-- outputs: {outputs}\n{body}\n"
    (folder / f"{name}.sql").write_text(text)


def _good(root: Path) -> Path:
    _write(root, "intermediate", "base", "events (kind = 'detector')",
           "select run_id, count(*) as n from events group by run_id")  # fmt: skip
    _write(root, "final", "top", "base, runs",
           "with final as (select b.n from base as b join runs as r using (run_id))\n"
           "select * from final")  # fmt: skip
    _write(root, "analyses", "adhoc", "registered_only (a table Python registers)",
           "select count(*) as n from registered_only")  # fmt: skip
    return root


def test_a_good_folder_loads_in_declared_order(tmp_path):
    queries = load_queries(_good(tmp_path))
    assert queries.order == ("base", "top")
    assert queries.views["top"].inputs == ("base", "runs")
    assert queries.closure(["top"]) == ["base", "top"]
    assert queries.base_tables(["top"]) == {"events"}
    assert queries.views["top"].label == "queries/final/top.sql"
    assert not queries.get("adhoc").is_view
    with pytest.raises(AcclabError, match="unknown metric 'nope'"):
        queries.get("nope")


@pytest.mark.parametrize(
    ("layer", "name", "inputs", "body", "message"),
    [
        ("final", "broken", "events", "selec count(*) as n from events", "syntax error"),
        ("final", "missing", "nothere", "select 1 as n from nothere",
         "declared input 'nothere' is neither a view"),
        ("final", "sneaky", "base", "select b.n from base as b join runs using (run_id)",
         "reads runs but its -- inputs: header does not declare it"),
        ("final", "stale", "base, events", "select n from base",
         "declares events, which the SQL does not read"),
        ("final", "prose", "base and the runs", "select n from base", "must list names"),
        ("final", "base", "events", "select 1 as n from events", "the name 'base' is taken"),
        ("final", "runs", "events", "select 1 as n from events", "is taken"),
    ],
)  # fmt: skip
def test_each_mistake_is_an_error_naming_the_file(tmp_path, layer, name, inputs, body, message):
    root = _good(tmp_path)
    _write(root, layer, name, inputs, body)
    with pytest.raises(AcclabError, match=message) as caught:
        load_queries(root)
    assert f"queries/{layer}/{name}.sql" in str(caught.value)


def test_a_cycle_is_an_error(tmp_path):
    _write(tmp_path, "intermediate", "one", "two", "select n from two")
    _write(tmp_path, "intermediate", "two", "one", "select n from one")
    with pytest.raises(AcclabError, match=r"views read each other \(one -> two -> one\)"):
        load_queries(tmp_path)


def test_a_header_without_a_field_is_an_error(tmp_path):
    (tmp_path / "final").mkdir()
    (tmp_path / "final" / "bare.sql").write_text(
        "-- bare: x\n-- inputs: runs\nselect 1 from runs\n"
    )
    with pytest.raises(AcclabError, match=r"queries/final/bare.sql: the header has no -- grain"):
        load_queries(tmp_path)


@pytest.mark.parametrize("layer", ["staging", "intermediate", "final", "analyses", "tests"])
@pytest.mark.parametrize("missing", [None, "inputs", "grain", "units", "outputs"])
def test_a_file_without_its_header_is_refused(tmp_path, layer, missing):
    """No header at all (missing None), or a header without one required field: the loader
    refuses the folder, naming the file and the field; the same file whole loads."""
    fields = {"inputs": "runs", "grain": "row", "units": "none", "outputs": "n"}
    body = "select count(*) as n from runs\n"
    header = "".join(f"-- {k}: {v}\n" for k, v in fields.items() if k != missing)
    text = body if missing is None else f"-- bare: a test file\n{header}{body}"
    (tmp_path / layer).mkdir()
    (tmp_path / layer / "bare.sql").write_text(text)
    with pytest.raises(AcclabError) as caught:
        load_queries(tmp_path)
    assert str(caught.value) == (
        f"queries/{layer}/bare.sql: the header has no -- {missing or 'inputs'}: line"
    )
    whole = "-- bare: a test file\n" + "".join(f"-- {k}: {v}\n" for k, v in fields.items())
    (tmp_path / layer / "bare.sql").write_text(whole + body)
    assert [f.label for f in load_queries(tmp_path).files()] == [f"queries/{layer}/bare.sql"]


def test_a_binding_error_names_the_file_and_drops_no_view(tmp_path):
    root = _good(tmp_path)
    _write(root, "final", "wrong_column", "base", "select no_such_column from base")
    queries = load_queries(root)  # parses: the column is only known when the view is bound
    con = duckdb.connect()
    con.register("events", events_schema().empty_table())
    con.register("runs", pa.table({"run_id": pa.array([], pa.string())}))
    with pytest.raises(AcclabError, match=r"queries/final/wrong_column.sql: .*no_such_column"):
        create_metric_views(con, queries)


def test_the_installed_folder_loads_and_every_file_is_read():
    # every .sql file on disk, found here independently of the loader, is one it loaded
    root = Path(__file__).resolve().parents[3] / "queries"
    on_disk = {(p.parent.name, p.stem) for p in root.glob("*/*.sql")}
    queries = load_queries()
    loaded = {(f.layer, f.name) for f in queries.files()}
    assert loaded == on_disk
    assert {layer for layer, _ in on_disk} == {"staging", "intermediate", "final", "analyses",
                                               "tables", "figures", "tests"}  # fmt: skip


def test_views_are_created_lazily_with_what_they_declare():
    con = duckdb.connect()
    con.register("runs", conform_runs(RUNS_SCHEMA.empty_table()))
    con.register("events", events_schema().empty_table())
    ensure_views(con, "select * from penetration")
    listed = "select view_name from duckdb_views() where not internal"
    views = {v for (v,) in con.execute(listed).fetchall()}
    # penetration declares throughput, which declares run_windows; nothing else is bound
    # (runs, events: the registrations)
    assert views - {"runs", "events"} == {"penetration", "throughput", "run_windows"}


def test_run_sql_restores_the_tunables_it_sets():
    con = connect_tables()
    con.execute("set variable ttc_threshold_s = 9.0")
    run_sql(con, "select 1", variables={"ttc_threshold_s": 1.5, "lost_time_positions": 3})
    assert con.execute("select getvariable('ttc_threshold_s')").fetchone()[0] == 9.0
    assert con.execute("select getvariable('lost_time_positions')").fetchone()[0] is None
    with pytest.raises(AcclabError):  # a failing query restores them too
        run_sql(con, "select * from no_such_table", variables={"ttc_threshold_s": 2.0})
    assert con.execute("select getvariable('ttc_threshold_s')").fetchone()[0] == 9.0


def _walk_tables(sql: str) -> set[str]:
    """The tables of a query by walking DuckDB's whole parse tree (slow, independent)."""
    import json

    tree = json.loads(duckdb.execute("select json_serialize_sql(?)", [sql]).fetchall()[0][0])
    found, ctes = set(), set()

    def walk(node):
        if isinstance(node, dict):
            if node.get("type") == "BASE_TABLE":
                found.add(node["table_name"].lower())
            if isinstance(node.get("cte_map"), dict):
                ctes.update(e["key"].lower() for e in node["cte_map"]["map"])
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(tree)
    return found - ctes


def test_the_fast_table_scan_agrees_with_a_full_parse_tree_walk():
    from pipeline.sql.loader import body_tables

    for sql in load_queries().files():
        text = sql.text.replace("{source}", "_source")
        assert body_tables(text, sql.label) == _walk_tables(text), sql.label
    tricky = 'with a as (select 1 from "We""ird") select * from a join t2 tablesample 10% using (x)'
    assert body_tables(tricky, "x") == _walk_tables(tricky) == {'we"ird', "t2"}


@pytest.mark.parametrize(
    ("layer", "value", "message"),
    [
        ("intermediate", "always", "takes 'per connection'"),
        ("tables", "per connection", "only a view (intermediate, final) can be materialized"),
    ],
)
def test_a_bad_materialized_header_is_an_error_naming_the_file(tmp_path, layer, value, message):
    folder = tmp_path / layer
    folder.mkdir()
    (folder / "m.sql").write_text(
        "-- m: one\n-- inputs: runs\n-- grain: g\n-- units: u\n-- outputs: run_id\n"
        f"-- materialized: {value}\nselect run_id from runs\n"
    )
    with pytest.raises(AcclabError, match=f"queries/{layer}/m.sql: .*{re.escape(message)}"):
        load_queries(tmp_path)


def test_materialized_views_and_the_tunables_they_depend_on():
    queries = load_queries()
    assert queries.views["hires_events"].materialized
    assert not queries.views["split_failures"].materialized
    # hires_events reads detector_config, which reads discharge_signal
    assert queries.variables("hires_events") == ("discharge_signal",)
