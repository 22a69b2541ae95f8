"""Paired intervals against SciPy, and verdicts and the paired SQL on hand-made logs."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pytest
from scipy import stats

from eventlog.schema import RUNS_SCHEMA, events_schema
from pipeline.analysis import paired
from pipeline.sql.catalog import connect_tables
from pipeline.sql.loader import run_sql


@pytest.mark.parametrize("df", [1, 2, 3, 5, 9, 29, 200])
@pytest.mark.parametrize("p", [0.6, 0.9, 0.975, 0.995])
def test_t_quantile_equals_scipy(p: float, df: int) -> None:
    assert paired.t_quantile(p, df) == pytest.approx(stats.t.ppf(p, df), rel=1e-9, abs=1e-9)
    assert paired.t_quantile(1 - p, df) == pytest.approx(stats.t.ppf(1 - p, df), rel=1e-9)


def test_t_interval_equals_scipy() -> None:
    d = np.array([-35.0, -115.0, 384.0, -12.0, -60.0, 20.0, -8.0, -90.0, 5.0, -41.0])
    iv = paired.paired_interval(d)
    low, high = stats.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
    assert (iv.t_low, iv.t_high) == pytest.approx((low, high), rel=1e-9)
    assert (
        iv.n == 10 and iv.mean == pytest.approx(d.mean()) and iv.sd == pytest.approx(d.std(ddof=1))
    )


def test_bootstrap_interval_close_to_scipy_percentile() -> None:
    rng = np.random.default_rng(3)
    d = rng.normal(-20.0, 30.0, size=12)
    iv = paired.paired_interval(d)
    ref = stats.bootstrap(
        (d,), np.mean, method="percentile", n_resamples=20_000, random_state=1
    ).confidence_interval
    width = ref.high - ref.low
    assert iv.boot_low == pytest.approx(ref.low, abs=0.05 * width)
    assert iv.boot_high == pytest.approx(ref.high, abs=0.05 * width)
    assert paired.paired_interval(d).boot_low == iv.boot_low  # fixed generator: same interval


def test_verdict_rules() -> None:
    below = paired.paired_interval([-10.0, -12.0, -9.0, -11.0])
    above = paired.paired_interval([10.0, 12.0, 9.0, 11.0])
    mixed = paired.paired_interval([-30.0, 25.0, -5.0, 8.0])
    one = paired.paired_interval([-10.0])
    assert paired.directional(below) == paired.SUPPORTS
    assert paired.directional(above) == paired.CONTRADICTS
    assert paired.directional(mixed) == paired.CANNOT_TELL
    assert paired.directional(one) == paired.CANNOT_TELL  # n = 1: no interval
    small = paired.paired_interval([-0.5, 0.2, -0.1, 0.3])
    assert paired.not_below(small, margin=5.0) == paired.SUPPORTS
    assert paired.not_below(below, margin=5.0) == paired.CONTRADICTS


def _study_log(effect_s: dict[str, float], seeds: range) -> tuple[pa.Table, pa.Table]:
    """Runs of every arm and seed; each run has one vehicle per route and class whose travel
    time is 600 + seed noise + the arm's effect (equipped 5 s faster)."""
    arms = [("none", "acc", 0.0, "none")] + [
        (arm, kind, share, links)
        for share in (0.25, 0.5, 0.75)
        for arm, kind, links in (
            ("acc", "acc", "none"), ("cacc_base", "cacc", "base"), ("cacc_extra", "cacc", "extra")
        )
    ]  # fmt: skip
    runs, events = [], []
    for seed in seeds:
        noise = 7.0 * ((seed * 37) % 11 - 5)
        for arm, kind, share, links in arms:
            run_id = f"{arm}-{share}-s{seed}"
            row = {f.name: None for f in RUNS_SCHEMA}
            row.update(run_id=run_id, batch_id=run_id, case_id=f"{arm}-{share}", simulator="sumo",
                       scenario="x", model="IDM", kind=kind, share=share, seed=seed,
                       created_at="", code_version="",
                       config_json=json.dumps({"platoon_links": links, "share": share,
                                               "kind": kind, "seed": seed}))  # fmt: skip
            runs.append(row)
            base = 600.0 + noise + effect_s[arm] * share * 4
            for k, (route, vtype) in enumerate(
                [(r, v) for r in ("A", "B") for v in ("ordinary", kind if share else "ordinary")]
            ):
                travel = base - (5.0 if vtype != "ordinary" else 0.0)
                common = {"run_id": run_id, "veh_id": k, "vtype": vtype, "source": "e",
                          "v": None, "gap": None}  # fmt: skip
                events.append(
                    {
                        **common,
                        "t": 0.0,
                        "kind": "depart",
                        "detail": f"route={route};class={vtype};scheduled_s=0",
                    }
                )
                events.append({**common, "t": travel, "kind": "arrive", "detail": None})
    return (
        pa.Table.from_pylist(runs, schema=RUNS_SCHEMA),
        pa.Table.from_pylist(events, schema=events_schema()),
    )


def test_paired_sql_and_verdicts_on_a_hand_made_study() -> None:
    # effects per unit share: ACC -40 s, CACC -80 s, extra links the same as base
    runs, events = _study_log({"none": 0.0, "acc": -10.0, "cacc_base": -20.0,
                               "cacc_extra": -20.0}, range(1, 9))  # fmt: skip
    con = connect_tables(runs, events=events)
    rows = run_sql(con, "select * from paired_travel_times").to_pylist()
    at = {(r["comparison"], r["share_pct"], r["route"], r["class"], r["seed"]): r for r in rows}
    # CACC - ACC at 50 %: (-20 - -10) * 0.5 * 4 = -20 s for every seed and vehicle class
    assert at[("cacc_vs_acc", 50, "A", "all", 3)]["diff_s"] == pytest.approx(-20.0)
    assert at[("acc_vs_0", 75, "B", "ordinary", 1)]["diff_s"] == pytest.approx(-30.0)
    assert at[("extra_vs_base", 25, "A", "all", 2)]["diff_s"] == pytest.approx(0.0)
    # steps: 0 -> 25 % is -20 s, each further step another -20 s
    assert at[("cacc_step", 25, "A", "all", 1)]["share_a_pct"] == 0
    assert at[("cacc_step", 50, "A", "all", 1)]["diff_s"] == pytest.approx(-20.0)
    # equipped minus ordinary of the same run: -5 s
    assert at[("equipped_vs_ordinary", 50, "A", "cacc_base", 4)]["diff_s"] == pytest.approx(-5.0)
    summary = {
        (r["claim"], r["route"]): r["verdict"]
        for r in paired.verdict_summary(paired.verdicts(con)).to_pylist()
    }
    claims = {c.key: c.text for c in paired.CLAIMS}
    assert summary[(claims["acc_reduces"], "A")] == paired.SUPPORTS
    assert summary[(claims["cacc_beats_acc"], "B")] == paired.SUPPORTS
    assert summary[(claims["equipped_gain_more"], "A")] == paired.SUPPORTS
    assert summary[(claims["extra_no_gain"], "A")] == paired.SUPPORTS
    # the 0 -> 25 % step is the biggest here: -20 s plus the first equipped vehicles' -2.5 s
    # in the all-vehicle mean, against -20 s for each later step
    steps = {
        r["evidence"]: r
        for r in paired.verdicts(con).to_pylist()
        if r["claim"] == claims["biggest_25_50"] and r["route"] == "A"
    }
    assert steps["step 25->50 minus step 0->25"]["mean_diff_s"] == pytest.approx(2.5)
    assert steps["step 25->50 minus step 0->25"]["verdict"] == paired.CONTRADICTS
    assert steps["step 25->50 minus step 50->75"]["verdict"] == paired.CANNOT_TELL
    assert summary[(claims["biggest_25_50"], "A")] == paired.CONTRADICTS


def test_verdicts_refuse_two_study_configurations() -> None:
    runs, events = _study_log({"none": 0.0, "acc": -10.0, "cacc_base": -20.0,
                               "cacc_extra": -20.0}, range(1, 3))  # fmt: skip
    other = runs.to_pylist()
    for r in other:
        r["run_id"] += "-long"
        r["config_json"] = json.dumps({**json.loads(r["config_json"]), "duration_s": 600})
    events2 = events.to_pylist()
    for e in events2:
        e["run_id"] += "-long"
    con = connect_tables(
        pa.concat_tables([runs, pa.Table.from_pylist(other, schema=RUNS_SCHEMA)]),
        events=pa.concat_tables([events, pa.Table.from_pylist(events2, schema=events_schema())]),
    )
    from pipeline.errors import AcclabError

    with pytest.raises(AcclabError, match="2 study configurations"):
        paired.verdicts(con)
