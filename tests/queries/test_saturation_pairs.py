"""queries/final/saturation_pairs.sql on a hand-made discharge: 8 vehicles of one green, the
HCM's positions >= 5 grouped by the leader's and the follower's type."""

import pytest

HEADWAYS_S = [3.0, 2.5, 2.2, 2.0, 1.8, 1.6, 1.0, 1.2]
VTYPES = ["ordinary", "cacc", "cacc", "ordinary", "cacc", "cacc", "cacc", "ordinary"]


@pytest.fixture
def rows(log):
    events = [log.signal_event("r1", 0.0, "signal_1", "G"),
              *log.detector_events("r1", log.crossing_times(HEADWAYS_S), VTYPES)]  # fmt: skip
    runs = log.runs_table([{"run_id": "r1", "case_id": "c", "kind": "cacc", "share": 0.5}])
    con = log.connect(runs, events)
    return {(r["leader_vtype"], r["vtype"]): r for r in log.query(con, "saturation_pairs")}


def test_positions_from_five_by_leader_pair(rows):
    assert set(rows) == {("ordinary", "cacc"), ("cacc", "cacc"), ("cacc", "ordinary")}
    assert rows[("ordinary", "cacc")]["saturation_headway_s"] == pytest.approx(1.8)
    cc = rows[("cacc", "cacc")]  # positions 6 and 7: 1.6 and 1.0 s
    assert (cc["n_headways"], cc["saturation_headway_s"]) == (2, pytest.approx(1.3))
    assert cc["sd_headway_s"] == pytest.approx(0.424, abs=1e-3)
    assert cc["saturation_flow_veh_per_h"] == 2769  # 3600 / 1.3
    assert rows[("cacc", "ordinary")]["saturation_headway_s"] == pytest.approx(1.2)
    assert cc["arm"] == "cacc_base" and cc["n_runs"] == 1


def test_start_up_positions_are_left_out_by_the_tunable(log):
    events = [log.signal_event("r1", 0.0, "signal_1", "G"),
              *log.detector_events("r1", log.crossing_times(HEADWAYS_S), VTYPES)]  # fmt: skip
    con = log.connect(log.runs_table([{"run_id": "r1", "kind": "cacc", "share": 0.5}]), events)
    rows = log.query(con, "saturation_pairs", saturation_from_position=2)
    got = {(r["leader_vtype"], r["vtype"]): r["n_headways"] for r in rows}
    # positions 2-8: o>c, c>c, c>o, o>c, c>c, c>c, c>o
    assert got == {("ordinary", "cacc"): 2, ("cacc", "cacc"): 3, ("cacc", "ordinary"): 2}
