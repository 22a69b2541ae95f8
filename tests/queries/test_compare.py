"""compare.sql (n, mean, sd a side, the difference) and the Welch interval that
compare_runs appends to its rows (pipeline.analysis.compare.with_welch), over a registered
run_metrics table; expectations worked by hand or from SciPy."""

import duckdb
import pyarrow as pa
import pytest

from pipeline.analysis.compare import with_welch

SCHEMA = pa.schema(
    [
        ("side", pa.string()),
        ("run_id", pa.string()),
        ("source", pa.string()),
        ("metric", pa.string()),
        ("key", pa.string()),
        ("value", pa.float64()),
    ]
)


def _compare(log, values_a, values_b, metric="saturation_headway_s", key="detector=x0"):
    rows = [
        {
            "side": side,
            "run_id": f"{side}{i}",
            "source": "saturation",
            "metric": metric,
            "key": key,
            "value": v,
        }
        for side, values in (("a", values_a), ("b", values_b))
        for i, v in enumerate(values)
    ]
    con = duckdb.connect()
    con.register("run_metrics", pa.Table.from_pylist(rows, schema=SCHEMA))
    return with_welch(con.sql(log.sql("compare")).to_arrow_table()).to_pylist()


def test_welch_known_answer(log):
    # a = 1, 2, 3; b = 2, 4, 6, 8: diff 3, se sqrt(1/3 + 20/12) = sqrt(2), Welch df 4.0755,
    # t(0.975, 4.0755) = 2.75628 (scipy): CI -0.89798 .. 6.89798
    (row,) = _compare(log, [1.0, 2.0, 3.0], [2.0, 4.0, 6.0, 8.0])
    assert (row["n_a"], row["n_b"]) == (3, 4)
    assert (row["mean_a"], row["mean_b"]) == (pytest.approx(2.0), pytest.approx(5.0))
    assert row["diff"] == pytest.approx(3.0)
    assert row["rel_diff"] == pytest.approx(1.5)
    assert (row["sd_a"], row["sd_b"]) == (pytest.approx(1.0), pytest.approx((20 / 3) ** 0.5))
    assert row["se_diff"] == pytest.approx(2**0.5)
    assert row["welch_df"] == pytest.approx(4.075471698)
    assert row["t_crit"] == pytest.approx(2.756285, rel=2e-3)
    assert row["ci95_low"] == pytest.approx(-0.897975, abs=0.01)
    assert row["ci95_high"] == pytest.approx(6.897975, abs=0.01)
    assert row["significant"] is False


def test_significant_difference_and_large_samples(log):
    a = [2.0 + 0.01 * (i % 5) for i in range(200)]
    b = [1.8 + 0.01 * (i % 5) for i in range(200)]
    (row,) = _compare(log, a, b)
    assert row["diff"] == pytest.approx(-0.2)
    assert row["t_crit"] == pytest.approx(1.966, abs=0.002)  # df ~ 398
    assert row["significant"] is True
    assert row["ci95_high"] < 0


def test_without_replicates_there_is_no_interval(log):
    (row,) = _compare(log, [2.0], [1.5, 1.7])
    assert row["diff"] == pytest.approx(-0.4)
    assert row["ci95_low"] is None and row["significant"] is None


def test_zero_spread_collapses_the_interval(log):
    (row,) = _compare(log, [2.0, 2.0], [1.5, 1.5])
    assert row["ci95_low"] == row["ci95_high"] == pytest.approx(-0.5)
    assert row["significant"] is True


def test_one_sided_metric_and_non_finite_values(log):
    (row,) = _compare(log, [1.0, float("nan"), 3.0], [])
    assert (row["n_a"], row["n_b"], row["mean_a"]) == (2, 0, pytest.approx(2.0))
    assert row["diff"] is None


def test_interval_matches_scipy(log):
    stats = pytest.importorskip("scipy.stats")
    np = pytest.importorskip("numpy")
    rng = np.random.default_rng(7)
    for n_a, n_b in [(2, 2), (2, 9), (3, 3), (5, 12), (20, 7), (40, 40)]:
        a = rng.normal(2.0, 0.3, n_a)
        b = rng.normal(1.8, 0.6, n_b)
        (row,) = _compare(log, list(a), list(b))
        want = stats.ttest_ind(b, a, equal_var=False).confidence_interval(0.95)
        half = (want.high - want.low) / 2
        assert row["welch_df"] == pytest.approx(stats.ttest_ind(b, a, equal_var=False).df)
        assert row["ci95_low"] == pytest.approx(want.low, abs=7e-3 * half)
        assert row["ci95_high"] == pytest.approx(want.high, abs=7e-3 * half)
