"""queries/final/macro_throughput.sql and macro_contours.sql on macro runs."""

from __future__ import annotations

import math

import duckdb
import numpy as np
import pyarrow as pa
import pytest

from pipeline.sql.catalog import connect_tables
from pipeline.sql.loader import load_queries
from simulators.macro import MacroConfig, integrate, simulate


@pytest.fixture(scope="module")
def con() -> duckdb.DuckDBPyConnection:
    configs = [
        MacroConfig(model="gipps", a_max_mps2=1.5),
        MacroConfig(model="iidm", a_max_mps2=1.5, record_every=20),
        MacroConfig.paper_literal(model="iidm", record_every=0),  # never leaves the jam
        MacroConfig(model="helly", experiment="free_road", count_window_s=30.0, record_every=0),
    ]
    results = [simulate(c) for c in configs]
    tables = {
        name: pa.concat_tables([r.tables()[name] for r in results])
        for name in ("runs", "steps", "events", "links")
    }
    return connect_tables(**tables)


def _sql(name: str) -> str:
    return load_queries().get(name).text  # any layer of queries/


def test_headers_name_inputs_grain_units_outputs() -> None:
    for name in ("macro_throughput", "macro_contours"):
        lines = _sql(name).splitlines()
        head = lines[: next(i for i, line in enumerate(lines) if not line.startswith("--"))]
        assert head[0].startswith(f"-- {name}: ")
        for key in ("-- inputs:", "-- grain:", "-- units:", "-- outputs:"):
            assert any(line.startswith(key) for line in head), (name, key)


def test_throughput_counts_crossings_in_the_window(con) -> None:
    rows = con.sql(_sql("macro_throughput")).to_arrow_table().to_pylist()
    by = {(r["model"], r["experiment"], r["flux"]): r for r in rows}
    assert len(rows) == 4
    # the count is floor(N(60)) + 1 (front convention, docs/macro.md), N(60) the integral
    # of the flux across x = 0 that the kernel returns (not the events the SQL counts)
    for model in ("gipps", "iidm"):
        tr = integrate(MacroConfig(model=model, record_every=0))
        n_60 = tr.det_f.sum() * 0.05
        assert by[(model, "red_light", "supply_limited")]["vehicles"] == math.floor(n_60) + 1
    # regression pins: the counts of docs/macro.md's table, produced by this code
    assert by[("gipps", "red_light", "supply_limited")]["vehicles"] == 22
    assert by[("iidm", "red_light", "supply_limited")]["vehicles"] == 19
    assert by[("iidm", "red_light", "supply_limited")]["flow_vph"] == pytest.approx(19 * 60)
    literal = by[("iidm", "red_light", "paper")]
    assert (literal["vehicles"], literal["gap_mode"], literal["first_t_s"]) == (0, "own", None)
    helly = by[("helly", "free_road", "supply_limited")]
    assert helly["window_s"] == 30.0
    # the same count as the plain micro-style query over the window
    plain = con.sql(
        "select count(*) from events e join runs r using (run_id) where r.model = 'helly' "
        "and e.kind = 'detector' and e.source = 'x0' and e.t < 30"
    ).fetchall()[0][0]
    assert helly["vehicles"] == plain
    assert helly["last_t_s"] < 30.0
    order = [(r["experiment"], r["model"], r["flux"]) for r in rows]
    assert order == [
        ("free_road", "helly", "supply_limited"),
        ("red_light", "gipps", "supply_limited"),
        ("red_light", "iidm", "paper"),
        ("red_light", "iidm", "supply_limited"),
    ]


def test_contours_rows_units_and_window(con) -> None:
    table = con.sql(_sql("macro_contours")).to_arrow_table()
    links = con.sql("select count(*) from links").fetchall()[0][0]
    assert table.num_rows == links
    d = table.slice(0, 240).to_pydict()
    assert d["x_m"][49] == 0.0 and d["x_mid_m"][49] == 2.5
    assert d["density_vpkm"][0] == pytest.approx(1000 / 9)
    late = con.sql(
        "select flow_vph, f * 3600 as ref from (" + _sql("macro_contours") + ") c "
        "join links l on l.run_id = c.run_id and l.t = c.t and l.link = c.link"
    ).fetchnumpy()
    np.testing.assert_allclose(late["flow_vph"], late["ref"])
    con.execute("set variable macro_x_min_m = 0")
    con.execute("set variable macro_x_max_m = 300")
    try:
        window = con.sql(_sql("macro_contours")).to_arrow_table()
    finally:
        con.execute("reset variable macro_x_min_m")
        con.execute("reset variable macro_x_max_m")
    x = np.asarray(window["x_m"])
    assert x.min() == 0.0 and x.max() == 300.0
    t = np.asarray(window["t"])
    run = window["run_id"].to_pylist()
    keys = list(zip(run, t, window["link"].to_pylist(), strict=True))
    assert keys == sorted(keys)


def test_contour_speed_is_null_only_where_the_link_is_empty(con) -> None:
    d = con.sql(_sql("macro_contours")).fetchnumpy()
    empty = d["density_vpkm"] < 0.01
    speed = d["speed_mps"]
    mask = np.ma.getmaskarray(speed)
    assert empty.any() and (~empty).any()
    np.testing.assert_array_equal(mask, empty)
    np.testing.assert_array_equal(
        np.ma.getdata(speed)[~empty], np.asarray(d["link_speed_mps"])[~empty]
    )
