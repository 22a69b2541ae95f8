"""The paired study on hand-made logs: the grouping SQL, the declared claims, their verdicts
and their power, each against values computed here from the log's construction or SciPy."""

from __future__ import annotations

import json
import math
from collections.abc import Callable

import numpy as np
import pyarrow as pa
import pytest
from scipy import stats as sps

from eventlog.schema import RUNS_SCHEMA, events_schema
from pipeline.analysis import paired, paper
from pipeline.sql.catalog import connect_tables
from pipeline.sql.loader import run_sql


def test_verdict_rules() -> None:
    below = paired.paired_interval([-10.0, -12.0, -9.0, -11.0])
    above = paired.paired_interval([10.0, 12.0, 9.0, 11.0])
    mixed = paired.paired_interval([-30.0, 25.0, -5.0, 8.0])
    one = paired.paired_interval([-10.0])
    assert paired.directional(below) == paired.SUPPORTS
    assert paired.directional(above) == paired.CONTRADICTS
    assert paired.directional(mixed) == paired.CANNOT_TELL
    assert paired.directional(one) == paired.CANNOT_TELL  # n = 1: no interval
    assert paired.decide(above, paired.ABOVE) == paired.SUPPORTS
    assert paired.decide(below, paired.ABOVE) == paired.CONTRADICTS
    small = paired.paired_interval([-0.5, 0.2, -0.1, 0.3])
    assert paired.not_below(small, margin=5.0) == paired.SUPPORTS
    assert paired.not_below(below, margin=5.0) == paired.CONTRADICTS


def test_every_claim_has_the_papers_difference_for_its_evidence() -> None:
    # the issue's own reading of Table 6: CACC - ACC at 50 % is 671 -> 658 on route A and
    # 546 -> 535 on route B
    diff = paper.CLAIM_DIFFERENCES_S
    assert diff[("cacc_vs_acc", "all", "A", 50, 50)] == 658 - 671 == -13
    assert diff[("cacc_vs_acc", "all", "B", 50, 50)] == 535 - 546 == -11
    # ACC 25 % on A: 695 vs 711 at 0 %; CACC 75 % ordinary on B: 516 vs 622
    assert diff[("acc_vs_0", "all", "A", 25, 0)] == -16
    assert diff[("cacc_vs_0", "ordinary", "B", 75, 0)] == -106
    # equipped - ordinary, CACC 50 % on A: 646 - 670; Table 7 extra - base at 75 % on B
    assert diff[("equipped_vs_ordinary", "cacc_base", "A", 50, 50)] == -24
    assert diff[("extra_vs_base", "all", "B", 75, 75)] == 508 - 511
    # second order: (658 - 671) - (694 - 695) and the steps (658 - 694) - (694 - 711)
    assert diff[("cacc_vs_acc_change", "all", "A", 50, 25)] == -12
    assert diff[("cacc_step_change", "all", "A", 50, 25)] == -36 - -17
    assert diff[("cacc_step_change", "all", "B", 75, 50)] == (511 - 535) - (535 - 605)
    for claim in paired.CLAIMS:
        for ev in claim.evidence:
            for route in ("A", "B"):
                for share in (ev.share_pct,) if ev.share_pct else (25, 50, 75):
                    lower = ev.share_a_pct if ev.share_a_pct is not None else share
                    if ev.comparison in ("acc_vs_0", "cacc_vs_0"):
                        lower = 0
                    assert (ev.comparison, ev.cls, route, share, lower) in diff, (claim.key, ev)


Jitter = Callable[[str, float, int], float]


def _study_log(
    effect_s: dict[str, float], seeds: range, jitter: Jitter | None = None
) -> tuple[pa.Table, pa.Table]:
    """Runs of every arm and seed; each run has one vehicle per route and class whose travel
    time is 600 + seed noise + the arm's effect x share x 4 + jitter(arm, share, seed)
    (equipped vehicles 5 s faster)."""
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
            base += jitter(arm, share, seed) if jitter else 0.0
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
    # the step to 75 % equals the step to 50 %: no side, and (no spread) shown smaller than
    # the paper's 21 s
    later = steps["step 50->75 minus step 25->50"]
    assert later["mean_diff_s"] == pytest.approx(0.0, abs=1e-9)
    assert later["verdict"] == paired.CANNOT_TELL and later["reason"] == paired.SMALLER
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


def _connect(runs: pa.Table, events: pa.Table):
    return connect_tables(runs, events=events)


EFFECTS = {"none": 0.0, "acc": -10.0, "cacc_base": -20.0, "cacc_extra": -20.0}
SEEDS = range(1, 7)
SWING = {1: 1.0, 2: -1.0, 3: 2.0, 4: -2.0, 5: 0.5, 6: -0.5}  # mean 0 over the seeds


def _all_mean(arm: str, share: float, seed: int, jitter: Jitter) -> float:
    """The all-vehicle mean of route A in one run of ``_study_log``, from its construction
    (the seed noise left out: it cancels in every same-seed difference)."""
    equipped = 2.5 if share else 0.0  # one of the two vehicles is 5 s faster
    return 600.0 + EFFECTS[arm] * share * 4 + jitter(arm, share, seed) - equipped


def test_paired_summary_groups_the_differences_in_seed_order() -> None:
    def jitter(arm: str, share: float, seed: int) -> float:
        return 8.0 * SWING[seed] * share if arm == "cacc_base" else 0.0

    con = _connect(*_study_log(EFFECTS, SEEDS, jitter))
    rows = run_sql(con, "select * from paired_summary").to_pylist()
    at = {(r["comparison"], r["route"], r["class"], r["share_pct"], r["share_a_pct"]): r
          for r in rows}  # fmt: skip
    assert len(at) == len(rows)  # one row per group
    keys = [(r["comparison"], r["context_id"], r["share_pct"], r["share_a_pct"], r["route"],
             r["class"]) for r in rows]  # fmt: skip
    assert keys == sorted(keys)

    def expect(diffs: list[float], row: dict) -> None:
        assert row["seeds"] == list(SEEDS) and row["n_seeds"] == len(SEEDS)
        assert row["diffs_s"] == pytest.approx(diffs, abs=1e-9)
        assert row["mean_diff_s"] == pytest.approx(float(np.mean(diffs)), abs=1e-9)
        assert row["sd_diff_s"] == pytest.approx(float(np.std(diffs, ddof=1)), abs=1e-9)

    def m(arm: str, share: float, seed: int) -> float:
        return _all_mean(arm, share, seed, jitter)

    gap = {s: [m("cacc_base", s / 100, k) - m("acc", s / 100, k) for k in SEEDS]
           for s in (25, 50, 75)}  # fmt: skip
    expect(gap[50], at[("cacc_vs_acc", "A", "all", 50, 50)])
    # CACC's gain over ACC at 50 % minus at 25 % of the same seed
    expect([g50 - g25 for g50, g25 in zip(gap[50], gap[25], strict=True)],
           at[("cacc_vs_acc_change", "A", "all", 50, 25)])  # fmt: skip
    step = {25: [m("cacc_base", 0.25, k) - m("none", 0.0, k) for k in SEEDS]}
    for s, lower in ((50, 25), (75, 50)):
        step[s] = [m("cacc_base", s / 100, k) - m("cacc_base", lower / 100, k) for k in SEEDS]
    expect(step[25], at[("cacc_step", "A", "all", 25, 0)])
    expect([a - b for a, b in zip(step[75], step[50], strict=True)],
           at[("cacc_step_change", "A", "all", 75, 50)])  # fmt: skip
    # the paired table reads these groups: its intervals are SciPy's paired t interval
    table = {(r["comparison"], r["route"], r["class"], r["share_pct"], r["share_a_pct"]): r
             for r in paired.paired_intervals(con).to_pylist()}  # fmt: skip
    row = table[("cacc_vs_acc", "A", "all", 50, 50)]
    low, high = sps.ttest_1samp(gap[50], 0.0).confidence_interval(0.95)
    assert (row["t_low_s"], row["t_high_s"]) == pytest.approx((low, high), rel=1e-9)


def _nct_power(diff: float, sd: float, n: int) -> float:
    c = sps.t.ppf(0.975, n - 1)
    lam = abs(diff) * math.sqrt(n) / sd
    return sps.nct.sf(c, n - 1, lam) + sps.nct.sf(c, n - 1, -lam)


def _cacc_vs_acc_50(amplitude_s: float, gap_s: float = -1.0) -> tuple[dict, list[float]]:
    """The verdict row of CACC - ACC at 50 % on route A when CACC's runs swing by
    ``amplitude_s`` x SWING around a CACC - ACC difference of ``gap_s``, and the
    differences."""
    effects = {**EFFECTS, "cacc_base": -10.0 + gap_s / 2.0}  # x 0.5 share x 4

    def jitter(arm: str, share: float, seed: int) -> float:
        return amplitude_s * SWING[seed] if arm == "cacc_base" else 0.0

    con = _connect(*_study_log(effects, SEEDS, jitter))
    rows = paired.verdicts(con).to_pylist()
    row = next(r for r in rows if r["evidence"] == "CACC - ACC at 50 %, all vehicles"
               and r["route"] == "A")  # fmt: skip
    diffs = [gap_s + amplitude_s * SWING[k] for k in SEEDS]
    return row, diffs


def test_cannot_tell_smaller_than_the_papers_effect() -> None:
    row, diffs = _cacc_vs_acc_50(1.0)  # sd about 1.4 s, the paper's effect -13 s
    assert row["verdict"] == paired.CANNOT_TELL and row["reason"] == paired.SMALLER
    assert row["paper_diff_s"] == -13.0 and row["paper_effect_s"] == -13.0
    assert row["n_seeds"] == 6 and row["sd_diff_s"] == pytest.approx(np.std(diffs, ddof=1))
    # TOST at +-13 s: the larger of the two one-sided p values, from SciPy on the diffs
    p = max(sps.ttest_1samp(diffs, -13.0, alternative="greater").pvalue,
            sps.ttest_1samp(diffs, 13.0, alternative="less").pvalue)  # fmt: skip
    assert row["tost_bound_s"] == 13.0 and row["tost_p"] == pytest.approx(p, rel=1e-9)
    assert row["tost_p"] < 0.05


def test_cannot_tell_underpowered_for_the_papers_effect() -> None:
    row, diffs = _cacc_vs_acc_50(30.0)  # sd about 42 s against the paper's 13 s
    sd = float(np.std(diffs, ddof=1))
    assert row["verdict"] == paired.CANNOT_TELL and row["reason"] == paired.UNDERPOWERED
    assert row["tost_p"] > 0.05
    # the minimum detectable difference has 80 % power (SciPy's nct), and exceeds 13 s
    assert _nct_power(row["mdd_s"], sd, 6) == pytest.approx(0.8, abs=1e-9)
    assert row["mdd_s"] > 13.0
    assert row["power_at_paper"] == pytest.approx(_nct_power(13.0, sd, 6), rel=1e-9)
    # seeds needed for the paper's 13 s: the first n with 80 % power, by brute force
    n = 2
    while _nct_power(13.0, sd, n) < 0.8:
        n += 1
    assert row["seeds_needed"] == n > 6
    summary = paired.verdict_summary(pa.Table.from_pylist([row], schema=paired.VERDICT_SCHEMA))
    (s,) = summary.to_pylist()
    assert (s["verdict"], s["seeds_needed"], s["reason"]) == ("cannot tell", n, "1 underpowered")
    assert s["mdd_s"] == row["mdd_s"]


def test_cannot_tell_not_resolved_at_enough_power() -> None:
    # -7 s with an sd of 8 s at n = 6: the interval spans 0, the study detects the paper's
    # 13 s with at least 80 % power, and the difference is not shown smaller than 13 s
    row, diffs = _cacc_vs_acc_50(8.0 / math.sqrt(2.1), gap_s=-7.0)
    sd = float(np.std(diffs, ddof=1))
    assert sd == pytest.approx(8.0)
    low, high = sps.ttest_1samp(diffs, 0.0).confidence_interval(0.95)
    assert low < 0 < high and row["verdict"] == paired.CANNOT_TELL
    assert _nct_power(13.0, sd, 6) >= 0.8 and row["mdd_s"] < 13.0
    assert row["seeds_needed"] <= 6 and row["tost_p"] >= 0.05
    assert row["reason"] == paired.NOT_RESOLVED


def test_no_gain_claim_measures_power_from_its_margin() -> None:
    def jitter(arm: str, share: float, seed: int) -> float:
        return 20.0 * SWING[seed] if arm == "cacc_extra" else 0.0

    con = _connect(*_study_log(EFFECTS, SEEDS, jitter))
    row = next(r for r in paired.verdicts(con).to_pylist()
               if r["evidence"].startswith("CACC extra - base links at 50 %")
               and r["route"] == "B")  # fmt: skip
    noise = {k: 7.0 * ((k * 37) % 11 - 5) for k in SEEDS}  # _study_log's seed noise
    base = [_all_mean("cacc_base", 0.5, k, lambda *_: 0.0) + noise[k] for k in SEEDS]
    margin = 0.02 * float(np.mean(base))
    assert (
        row["threshold_s"] == pytest.approx(-margin)
        and f"margin {margin:.0f} s" in (row["evidence"])
    )
    # Table 7, route B, 50 %: 534 - 535 = -1 s; the effect to resolve is its distance above
    # minus the margin, the equivalence bound the margin
    assert row["paper_diff_s"] == -1.0
    assert row["paper_effect_s"] == pytest.approx(margin - 1.0)
    assert row["tost_bound_s"] == pytest.approx(margin)
    diffs = [20.0 * SWING[k] for k in SEEDS]
    sd = float(np.std(diffs, ddof=1))
    assert row["power_at_paper"] == pytest.approx(_nct_power(margin - 1.0, sd, 6), rel=1e-9)


def test_one_seed_has_no_power() -> None:
    con = _connect(*_study_log(EFFECTS, range(1, 2)))
    rows = paired.verdicts(con).to_pylist()
    assert rows and all(r["reason"] == paired.ONE_SEED and r["mdd_s"] is None for r in rows)
    assert all(r["paper_diff_s"] is not None for r in rows)


def test_verdicts_on_a_scenario_without_routes_a_and_b() -> None:
    # a user's scenario has no route labels: the claims are judged over all its vehicles
    # (route group 'all'), with the same numbers as the labelled log's vehicles
    runs, events = _study_log({"none": 0.0, "acc": -10.0, "cacc_base": -20.0,
                               "cacc_extra": -20.0}, range(1, 6))  # fmt: skip
    unlabelled = events.to_pylist()
    for e in unlabelled:
        if e["kind"] == "depart":
            e["detail"] = e["detail"].replace("route=A;", "route=;").replace("route=B;", "route=;")
    con = connect_tables(runs, events=pa.Table.from_pylist(unlabelled, schema=events_schema()))
    rows = paired.verdicts(con).to_pylist()
    assert {r["route"] for r in rows} == {"all"}
    claims = {c.key: c.text for c in paired.CLAIMS}
    summary = {(r["claim"], r["route"]): r["verdict"] for r in
               paired.verdict_summary(paired.verdicts(con)).to_pylist()}  # fmt: skip
    assert summary[(claims["acc_reduces"], "all")] == paired.SUPPORTS
    assert summary[(claims["cacc_beats_acc"], "all")] == paired.SUPPORTS
    # CACC - ACC at 50 %: -20 s for every vehicle, as on the labelled routes
    (cacc_50,) = [r for r in rows if r["claim"] == claims["cacc_beats_acc"]
                  and r["evidence"].endswith("50 %")] or [None]  # fmt: skip
    if cacc_50 is not None:
        assert cacc_50["mean_diff_s"] == pytest.approx(-20.0)
