"""pipeline/analysis/mechanism.py: the "why" paragraph quotes the mechanism tables' own cells
(hand-made tables below), and the auto-links interval is SciPy's paired t interval."""

from __future__ import annotations

import pyarrow as pa
import pytest
from scipy import stats as sps

from pipeline.analysis import mechanism


def _segment(arm, share, route, segment, approach, delay, time, dshare, n_veh=100):
    return {"context_id": "c", "arm": arm, "share_pct": share, "route": route, "vtype": "all",
            "segment": segment, "edges": approach or "x", "approach": approach, "n_runs": 10,
            "n_veh": n_veh, "time_per_veh_s": time, "delay_per_veh_s": delay,
            "delay_share": dshare}  # fmt: skip


def _tables(auto=()):
    segments = [
        _segment("none", 0, "A", "J1", "m0", 20.0, 40.0, 0.2),
        _segment("none", 0, "A", "J2", "m1", 90.0, 120.0, 0.7),
        _segment("none", 0, "A", "none", None, 5.0, 30.0, 0.1),
        _segment("acc", 50, "A", "J2", "m1", 60.0, 80.0, 0.6),
        _segment("cacc_base", 50, "A", "J2", "m1", 45.5, 70.0, 0.55, n_veh=101),
    ]
    service = [
        {"context_id": "c", "arm": a, "share_pct": p, "tls": "J2", "approach": "m1",
         "n_greens": g, "served_per_green_veh": v, "clear_share": c}
        for a, p, g, v, c in (("none", 0, 300, 15.9, 0.19), ("acc", 50, 290, 17.5, 0.8),
                              ("cacc_base", 50, 280, 18.1, 0.9))
    ]  # fmt: skip
    platoons = [{"context_id": "c", "arm": "cacc_base", "share_pct": 50, "n_runs": 10,
                 "link_edges": "m1,m2", "n_cacc_on_links": 255, "n_joined": 196,
                 "join_share": 0.769, "n_platoons": 80, "mean_platoon_size_veh": 2.79,
                 "max_platoon_size_veh": 7, "follower_time_per_joined_s": 61.9}]  # fmt: skip
    pairs = [{"context_id": "c", "arm": "cacc_base", "share_pct": 50, "leader_vtype": "cacc",
              "vtype": "cacc", "n_headways": 477, "saturation_headway_s": 1.745}]  # fmt: skip
    return {
        "segment_delays": pa.Table.from_pylist(segments),
        "approach_service": pa.Table.from_pylist(service),
        "platoon_participation": pa.Table.from_pylist(platoons),
        "saturation_pairs": pa.Table.from_pylist(pairs),
        "auto_links": pa.Table.from_pylist(list(auto), schema=mechanism.AUTO_SCHEMA),
    }


def test_the_paragraph_quotes_the_tables():
    text = " ".join(mechanism.why_sentences(_tables()))
    # the bottleneck: the largest delay share at 0 % (J2, 70 %), not J1
    assert "segment ending at signal J2 (edges m1) holds 70 % of the route's delay" in text
    assert "90.0 s per vehicle of 120.0 s spent there (n = 100 vehicles, 10 runs)" in text
    assert "60.0 s with ACC (n = 100) and 45.5 s with CACC with the base links (n = 101)" in text
    assert "Its approach m1 is one of the platoon links (m1, m2)." in text
    assert "15.9 vehicles per green and 19 % of greens cleared at 0 % (n = 300 greens)" in text
    assert "18.1 vehicles per green and 90 % of greens cleared at CACC 50 % (n = 280" in text
    assert "196 of the 255 CACC vehicles on the platoon links joined a platoon (77 %" in text
    assert "80 platoons of 2.79 vehicles on average (at most 7)" in text
    assert "cacc behind cacc 1.75 s (n = 477)" in text
    assert "Route B" not in text  # no route B rows: nothing said about it


def test_no_edge_exits_no_paragraph():
    empty = {k: t.slice(0, 0) for k, t in _tables().items()}
    assert mechanism.why_sentences(empty) == []


def test_auto_links_interval_is_scipy_paired_t(monkeypatch):
    diffs = [-10.0, -6.0, 3.0, -4.5]
    summary = pa.Table.from_pylist([{
        "scenario": "arterial", "context_id": "c", "share_pct": 50, "auto_edges": "m1,m2",
        "route": "A", "vtype": "all", "n_seeds": 4, "mean_base_s": 100.0, "mean_auto_s": 95.6,
        "mean_diff_s": -4.4, "seeds": [1, 2, 3, 4], "diffs_s": diffs}])  # fmt: skip
    monkeypatch.setattr(mechanism, "run_metric", lambda _con, name: summary)  # the SQL's rows
    con = None
    row = mechanism.auto_links(con).to_pylist()[0]
    low, high = sps.t.interval(0.95, 3, loc=sum(diffs) / 4, scale=sps.sem(diffs))
    assert row["mean_diff_s"] == pytest.approx(-4.375)
    assert (row["t_low_s"], row["t_high_s"]) == (pytest.approx(low), pytest.approx(high))
    tables = _tables([row])
    text = " ".join(mechanism.why_sentences(tables))
    assert (
        f"(m1,m2) minus the base links at 50 % CACC, route A: -4.4 s [{low:.1f}, {high:.1f}]"
        in text
        and "n = 4 seeds" in text
    )


def test_the_finder_arm_is_told_from_the_base_links():
    tables = _tables()
    base = tables["platoon_participation"].to_pylist()[0]
    rows = [
        {**base, "platoon_links": "base"},
        {**base, "platoon_links": '["m1"]', "link_edges": "m1", "n_joined": 150},
    ]
    tables["platoon_participation"] = pa.Table.from_pylist(rows)
    text = " ".join(mechanism.why_sentences(tables))
    assert "At 50 % CACC (base links), 196 of the 255" in text
    assert "At 50 % CACC (the finder's links m1), 150 of the 255" in text
