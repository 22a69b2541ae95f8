"""The contract of EVERY SQL file under queries/ (every layer): a header with name, inputs,
grain, units and outputs; lines of at most 100 characters; and the declared outputs equal the
columns of the file's result, in order, over a real small run (micro, through the catalog's
staging and views)."""

from __future__ import annotations

import re
from pathlib import Path

import pyarrow as pa
import pytest

ROOT = Path(__file__).resolve().parents[2] / "queries"
FILES = sorted(ROOT.glob("*/*.sql"))  # found on disk here, not by the loader under test


def declared_outputs(text: str) -> list[str]:
    """The column names of an ``-- outputs:`` text: the first name of each comma-separated
    item outside parentheses (``a_max (m/s2), kind`` -> a_max, kind)."""
    items, depth, current = [], 0, []
    for char in text:
        depth += {"(": 1, ")": -1}.get(char, 0)
        if depth == 0 and char == ",":
            items.append("".join(current))
            current = []
        elif depth == 0 and char not in "()":
            current.append(char)
    items.append("".join(current))
    names = [re.match(r"[A-Za-z_][A-Za-z0-9_]*", i.strip()) for i in items]
    return [m.group(0) for m in names if m]


def test_declared_outputs_parser():
    assert declared_outputs("a (m, s), b_s (s), c = 60 / d (eq. x, y),\n e") == [
        "a",
        "b_s",
        "c",
        "e",
    ]


@pytest.fixture(scope="module")
def real_con(micro_con):
    from simulators.micro import MicroConfig

    con = micro_con(MicroConfig(model="iidm", experiment="red_light", n_vehicles=8))
    strings = pa.schema([(n, pa.string()) for n in ("study_id", "name", "batch_id", "role")])
    con.register("study_batches", strings.empty_table())  # the catalog's own tables
    con.register("batches", con.sql("select distinct batch_id from runs").to_arrow_table())
    return con


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_sql_file_keeps_its_contract(path, real_con):
    from pipeline.sql.loader import load_queries, parse_header

    text = path.read_text()
    lines = text.splitlines()
    layer, name = path.parent.name, path.stem
    prefix = f"stg_{name}" if layer == "staging" else name
    assert lines[0].startswith(f"-- {prefix}: "), lines[0]
    for field in ("inputs", "grain", "units", "outputs"):
        assert any(line.startswith(f"-- {field}: ") for line in lines), field
    assert max(len(line) for line in lines) <= 100
    # the one optional key with a fixed value: a view computed once per catalog connection
    flags = [line for line in lines if line.startswith("-- materialized:")]
    assert flags in ([], ["-- materialized: per connection"]), flags
    assert not flags or layer in ("intermediate", "final")
    declared = declared_outputs(parse_header(text)["outputs"])
    if layer == "staging":
        source = f"_contract_{name}"
        real_con.register(source, real_con.table(name).to_arrow_table())
        sql = text.replace("{source}", source)
    elif layer == "analyses":  # compare.sql reads the long table compare_runs registers
        real_con.register("run_metrics", pa.table({
            "side": pa.array([], pa.string()), "run_id": pa.array([], pa.string()),
            "source": pa.array([], pa.string()), "metric": pa.array([], pa.string()),
            "key": pa.array([], pa.string()), "value": pa.array([], pa.float64())}))  # fmt: skip
        sql = text
    else:
        sql = text  # the query layers bind with their variables unset (typed casts)
        if layer in ("tables", "figures"):
            assert load_queries().query(name).layer == layer
        elif layer != "tests":  # a view's layer is its folder, its name the file's
            assert load_queries().get(name).layer == layer
    columns = [row[0] for row in real_con.execute(f"describe {sql}").fetchall()]
    assert declared == columns
