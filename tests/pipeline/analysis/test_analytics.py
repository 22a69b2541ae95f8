"""pipeline.analysis.analytics: the analyze entry points, tunables, the SQL files."""

import re

import polars as pl
import pytest

from pipeline.analysis import analytics
from pipeline.errors import AcclabError
from pipeline.run.runner import ensure_batch
from pipeline.sql.catalog import open_catalog
from simulators.micro.config import MicroConfig

MY_METRICS = (
    "discharge_headways",
    "saturation",
    "discharge",
    "discharge_pairs",
    "fundamental",
    "safety",
    "safety_vehicles",
    "braking",
    "run_travel_times",
    "compare",
)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("analytics")
    for model in ("iidm", "helly"):
        ensure_batch(d, "micro", MicroConfig(model=model, experiment="red_light", n_vehicles=30))
    return d


@pytest.fixture(scope="module")
def con(data_dir):
    return open_catalog(data_dir)


def _parquet(data_dir, name: str) -> pl.DataFrame:
    """A table of every batch, read with polars from the Parquet files (not through SQL)."""
    return pl.concat([pl.read_parquet(f) for f in sorted(data_dir.glob(f"store/*/{name}.parquet"))])


def test_discharge_tables(con):
    tables = analytics.discharge(con)
    assert list(tables) == ["saturation", "discharge", "discharge_pairs"]
    sat = tables["saturation"].to_pylist()
    assert {r["model"] for r in sat} == {"iidm", "helly"}
    for r in sat:  # one lane: saturation flow = 3600 s/h / saturation headway
        assert r["saturation_flow_veh_per_h"] == pytest.approx(3600 / r["saturation_headway_s"])
    assert all(r["detector"] == "x0" and r["n_cycles"] == 1 for r in sat)
    with_rows = analytics.discharge(con, include_headways=True, lost_time_positions=3)
    assert with_rows["discharge_headways"].num_rows == sum(r["n_vehicles"] for r in sat)
    for a, b in zip(sat, with_rows["saturation"].to_pylist(), strict=True):
        assert len(b["mean_first_headways_s"]) == 3
        assert b["start_up_lost_time_s"] != a["start_up_lost_time_s"]
    with pytest.raises(AcclabError):
        analytics.discharge(con, saturation_from_position=1)


def test_fundamental_and_safety_tables(con, data_dir):
    fd = analytics.fundamental(con, window_s=5.0, window_m=25.0).to_pylist()
    assert {r["source"] for r in fd} == {"micro", "equilibrium"}
    assert {r["x_end_m"] - r["x_start_m"] for r in fd if r["source"] == "micro"} == {25.0}
    with pytest.raises(AcclabError):
        analytics.fundamental(con, window_s=0.0)
    tables = analytics.safety(con, include_vehicles=True)
    assert list(tables) == ["safety", "braking", "safety_vehicles"]
    braking = {r["model"]: r for r in tables["braking"].to_pylist() if r["vtype"] == "all"}
    assert braking["helly"]["max_decel_m_per_s2"] > braking["iidm"]["max_decel_m_per_s2"]
    # the largest deceleration is -min(a) over the model's steps rows (polars, from Parquet)
    steps = _parquet(data_dir, "steps").with_columns(pl.col("run_id").cast(pl.String))
    steps = steps.join(_parquet(data_dir, "runs"), on="run_id")
    for model, row in braking.items():
        min_a = steps.filter(pl.col("model") == model)["a"].min()
        assert row["max_decel_m_per_s2"] == pytest.approx(-min_a, rel=1e-12), model
    # Helly brakes harder than the paper's comfortable b = 2 m/s^2 (its complaint), IIDM not
    assert braking["helly"]["max_decel_m_per_s2"] > 2.0 > braking["iidm"]["max_decel_m_per_s2"]
    assert tables["safety_vehicles"].num_rows == 60
    assert set(analytics.analyze(con, "safety")) == {"safety", "braking"}
    with pytest.raises(AcclabError):
        analytics.analyze(con, "nonsense")


def test_variables_are_restored(con):
    con.execute("set variable lost_time_positions = 2")
    analytics.discharge(con, lost_time_positions=4)
    assert con.execute("select getvariable('lost_time_positions')").fetchone()[0] == 2
    assert con.execute("select getvariable('saturation_from_position')").fetchone()[0] is None
    con.execute("reset variable lost_time_positions")
    with pytest.raises(AcclabError):
        analytics.run_metric(con, "saturation", {"bad name": 1})
    with pytest.raises(AcclabError):
        analytics.run_metric(con, "no_such_metric")


def test_metric_files_follow_the_contract():
    # the full contract of every SQL file (every layer) is tests/queries/test_contract.py
    from pipeline.sql.loader import load_queries, metric_names

    for name in metric_names():  # every view and analysis of queries/, not only these
        text = analytics.metric_sql(name)
        lines = text.splitlines()
        assert lines[0].startswith(f"-- {name}: "), name
        header = "\n".join(line for line in lines if line.startswith("--"))
        assert re.search(r"\nfinal as \(\n", text), name
        assert re.search(r"\nselect \* from final\norder by", text), name
        for variable in re.findall(r"getvariable\('([a-z_0-9]+)'\)", text):
            assert variable in header, (name, variable)  # every tunable is documented
        # every view it builds on is a declared input (load_queries checks the SQL against it)
        assert set(load_queries().get(name).inputs) <= {*load_queries().views, "runs",
            "steps", "events", "links", "run_metrics"}, name  # fmt: skip


def test_shared_ctes_do_not_drift():
    # the discharge tables build on the discharging queue of discharge_headways.sql, the
    # safety tables on the per-row surrogates of safety_steps.sql (views): one copy of each
    for name in ("saturation", "discharge", "discharge_pairs"):
        assert "from discharge_headways" in analytics.metric_sql(name), name
    for name in ("safety", "safety_vehicles", "braking"):
        assert "from safety_steps" in analytics.metric_sql(name), name


def test_configuration_note_names_what_tells_rows_apart():
    import json

    import pyarrow as pa

    from eventlog.schema import RUNS_SCHEMA
    from pipeline.analysis.analytics import configuration_note
    from pipeline.sql.catalog import connect_tables

    def run(run_id, case_id, **config):
        row = {f.name: None for f in RUNS_SCHEMA}
        row.update(run_id=run_id, batch_id=case_id, case_id=case_id, simulator="micro",
                   created_at="", code_version="", config_json=json.dumps(config))  # fmt: skip
        return row

    base = {"model": "iidm", "share": 0.5, "seed": 0, "ordinary": {"tau_s": 2.05}}
    runs = pa.Table.from_pylist(
        [
            run("a-r000", "a", **base),
            run("a-r001", "a", **{**base, "seed": 1}),  # another seed: the same case
            run("b-r000", "b", **{**base, "share": 0.25}),  # an axis of the table: not named
            run("c-r000", "c", **{**base, "ordinary": {"tau_s": 1.8}}),
        ],
        schema=RUNS_SCHEMA,
    )
    con = connect_tables(runs)
    table = pa.table({"case_id": ["a", "b", "c"]})
    note = configuration_note(con, table)
    assert note == (
        "the rows come from 3 configurations that also differ in: ordinary.tau_s (1.8, 2.05)"
    )
    assert configuration_note(con, pa.table({"x": [1]})) is None
