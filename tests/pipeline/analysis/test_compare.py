"""pipeline.analysis.compare: two run selections side by side, via the real store and catalog."""

import pytest

from pipeline.analysis.compare import compare_runs, resolve_selection, run_metrics_table
from pipeline.errors import AcclabError
from pipeline.run.runner import ensure_batch
from pipeline.sql.catalog import create_metric_views, open_catalog
from pipeline.sql.loader import run_metric
from simulators.micro.config import MicroConfig

BASE = {"model": "iidm", "experiment": "free_road", "share": 0.5, "n_vehicles": 40}


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("compare")
    ensure_batch(d, "micro", MicroConfig(kind="acc", replicates=4, **BASE))
    ensure_batch(d, "micro", MicroConfig(kind="cacc", replicates=4, **BASE))
    return d


@pytest.fixture
def con(data_dir):
    return open_catalog(data_dir)


def test_side_by_side_with_welch_interval(con):
    table = compare_runs(con, "kind = 'acc'", "kind = 'cacc'")
    rows = {(r["source"], r["metric"], r["key"]): r for r in table.to_pylist()}
    assert {s for s, _, _ in rows} == {"saturation", "throughput", "safety"}
    thr = rows[("throughput", "veh_per_min", "detector=x0")]
    assert (thr["n_a"], thr["n_b"]) == (4, 4)
    # cross-check against the throughput query itself
    per_run = run_metric(con, "throughput").to_pylist()
    kinds = dict(con.execute("select run_id, kind from runs").fetchall())
    mean = {
        k: sum(r["veh_per_min"] for r in per_run if kinds[r["run_id"]] == k) / 4
        for k in ("acc", "cacc")
    }
    assert thr["mean_a"] == pytest.approx(mean["acc"])
    assert thr["diff"] == pytest.approx(mean["cacc"] - mean["acc"])
    assert thr["ci95_low"] < thr["diff"] < thr["ci95_high"]
    sat = rows[("saturation", "saturation_headway_s", "detector=x0")]
    assert sat["ci95_low"] is not None and sat["welch_df"] > 1
    # CACC vehicles keep shorter time gaps than ACC ones (tau 0.8 s vs 1.1 s)
    gap = rows[("safety", "min_time_gap_s", "vtype=all")]
    assert gap["diff"] < 0 and gap["significant"] is True
    assert ("safety", "min_time_gap_s", "vtype=cacc") in rows
    # sorted in SQL by source, metric, key
    keys = [(r["source"], r["metric"], r["key"]) for r in table.to_pylist()]
    assert keys == sorted(keys)


def test_selections_by_run_ids(con):
    acc = resolve_selection(con, "kind = 'acc'")
    cacc = resolve_selection(con, "kind = 'cacc'")
    assert len(acc) == len(cacc) == 4
    by_ids = compare_runs(con, acc, cacc).to_pylist()
    by_predicate = compare_runs(con, "kind = 'acc'", "kind = 'cacc'").to_pylist()
    assert len(by_ids) == len(by_predicate)
    for x, y in zip(by_ids, by_predicate, strict=True):
        assert (x["source"], x["metric"], x["key"]) == (y["source"], y["metric"], y["key"])
        if y["diff"] is None:  # a metric one side lacks (approx(None) is an error in pytest 9.2)
            assert x["diff"] is None
        else:
            assert x["diff"] == pytest.approx(y["diff"], rel=1e-9, abs=1e-12)  # summation order
    long = run_metrics_table(con, acc[:1], acc[:2])
    assert set(long.column("side").to_pylist()) == {"a", "b"}
    # a run in both selections is on both sides
    both = [r for r in long.to_pylist() if r["run_id"] == acc[0] and r["metric"] == "vehicles"]
    assert sorted(r["side"] for r in both) == ["a", "b"]


def test_tunables_reach_the_metrics(con):
    strict = compare_runs(
        con, "kind = 'acc'", "kind = 'cacc'", variables={"time_gap_threshold_s": 3.0}
    )
    loose = compare_runs(con, "kind = 'acc'", "kind = 'cacc'")

    def pick(table):
        wanted = ("share_time_gap_below", "vtype=all")
        return next(r for r in table.to_pylist() if (r["metric"], r["key"]) == wanted)

    assert pick(strict)["mean_a"] > pick(loose)["mean_a"]
    assert con.execute("select getvariable('time_gap_threshold_s')").fetchone()[0] is None


def test_bad_selections_are_one_line_errors(con):
    with pytest.raises(AcclabError, match="matches no run"):
        compare_runs(con, "model = 'gipps'", "kind = 'acc'")
    with pytest.raises(AcclabError, match="no run 'nope'"):
        compare_runs(con, ["nope"], "kind = 'acc'")
    with pytest.raises(AcclabError, match="SQL error"):
        compare_runs(con, "no_such_column = 1", "kind = 'acc'")
    with pytest.raises(AcclabError):
        compare_runs(con, [], "kind = 'acc'")


def test_travel_times_of_sumo_like_runs():
    # two SUMO-like runs per side with known travel times; no steps (safety left out), no
    # detector events (saturation, throughput left out)
    import duckdb
    import pyarrow as pa

    from eventlog.schema import LINKS_SCHEMA, RUNS_SCHEMA, events_schema, steps_schema

    travel = {"a-r000": 100.0, "a-r001": 110.0, "b-r000": 80.0, "b-r001": 84.0}
    runs = pa.Table.from_pylist(
        [
            {
                "run_id": r,
                "batch_id": r[0],
                "simulator": "sumo",
                "share": 0.0 if r[0] == "a" else 0.5,
                "config_json": "{}",
                "created_at": "now",
                "code_version": "test",
            }
            for r in travel
        ],
        schema=RUNS_SCHEMA,
    )
    events = []
    for r, tt in travel.items():
        for veh, (depart, extra) in enumerate([(0.0, 0.0), (10.0, 20.0)]):
            common = {"run_id": r, "veh_id": veh, "vtype": "ordinary", "source": "e"}
            events.append(
                {**common, "t": depart, "kind": "depart", "detail": f"route=A;scheduled_s={depart}"}
            )
            events.append({**common, "t": depart + tt + extra, "kind": "arrive", "detail": None})
    con = duckdb.connect()
    con.register("runs", runs)
    con.register("events", pa.Table.from_pylist(events, schema=events_schema()))
    con.register("steps", steps_schema().empty_table())
    con.register("links", LINKS_SCHEMA.empty_table())
    create_metric_views(con)
    rows = {
        (r["metric"], r["key"]): r for r in compare_runs(con, "share = 0", "share > 0").to_pylist()
    }
    assert {r["source"] for r in rows.values()} == {"run_travel_times"}
    tt = rows[("mean_travel_time_s", "route=A, vtype=all")]
    # per run the mean of (tt, tt + 20): a = 110, 120; b = 90, 94
    assert (tt["mean_a"], tt["mean_b"]) == (pytest.approx(115.0), pytest.approx(92.0))
    assert tt["diff"] == pytest.approx(-23.0)
    # two runs a side and unequal spreads: Welch df 1.3, the interval is wide
    assert tt["welch_df"] == pytest.approx(841 / 641)
    assert tt["significant"] is False and tt["ci95_low"] < -23.0 < tt["ci95_high"]
    # the interval is SciPy's Welch interval of the four run means (exact t quantile)
    from scipy import stats as sps

    ref = sps.ttest_ind([90.0, 94.0], [110.0, 120.0], equal_var=False)
    assert (tt["ci95_low"], tt["ci95_high"]) == pytest.approx(
        tuple(ref.confidence_interval(0.95)), rel=1e-12
    )
    assert tt["t_crit"] == pytest.approx(sps.t.ppf(0.975, 841 / 641), rel=1e-12)
    assert rows[("n_arrived", "route=all, vtype=all")]["diff"] == 0.0
