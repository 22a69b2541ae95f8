"""discharge_pairs.sql: headways by vehicle type and type of the vehicle in front."""

import pytest

from simulators.micro.config import MicroConfig


def _by_pair(rows):
    return {(r["case_id"], r["vtype"], r["leader_vtype"]): r for r in rows}


def test_pairs_and_rollups(log):
    # queue O C C O C C C O: headways chosen by pair; position 1 (from green) is left out
    vtypes = ["ordinary", "cacc", "cacc", "ordinary", "cacc", "cacc", "cacc", "ordinary"]
    pair_headway = {
        ("cacc", "ordinary"): 1.6,
        ("cacc", "cacc"): 1.2,
        ("ordinary", "cacc"): 2.5,
    }
    headways = [0.5] + [
        pair_headway[(v, lead)] for v, lead in zip(vtypes[1:], vtypes, strict=False)
    ]
    con = log.connect(
        log.runs_table([{"run_id": "c-r000", "kind": "cacc", "share": 0.6}]),
        log.detector_events("c-r000", log.crossing_times(headways), vtypes),
    )
    pairs = _by_pair(log.query(con, "discharge_pairs"))
    cc = pairs[("c", "cacc", "cacc")]
    assert (cc["n_headways"], cc["mean_headway_s"]) == (3, pytest.approx(1.2))
    # positions 5+ only: 5 (C behind O), 6 (C behind C), 7 (C behind C), 8 (O behind C)
    assert cc["n_saturated_headways"] == 2
    assert cc["saturation_headway_s"] == pytest.approx(1.2)
    assert cc["saturation_flow_veh_per_h"] == pytest.approx(3000.0)
    co = pairs[("c", "cacc", "ordinary")]
    assert (co["n_headways"], co["mean_headway_s"]) == (2, pytest.approx(1.6))
    assert co["n_saturated_headways"] == 1
    assert pairs[("c", "ordinary", "cacc")]["mean_headway_s"] == pytest.approx(2.5)
    assert pairs[("c", "cacc", "all")]["mean_headway_s"] == pytest.approx((2 * 1.6 + 3 * 1.2) / 5)
    every = pairs[("c", "all", "all")]
    assert every["n_headways"] == 7
    assert every["saturation_headway_s"] == pytest.approx((1.6 + 1.2 + 1.2 + 2.5) / 4)
    assert ("c", "cacc", "none") not in pairs
    assert set(pairs) == {
        ("c", v, lead)
        for v, lead in [
            ("all", "all"),
            ("all", "cacc"),
            ("all", "ordinary"),
            ("cacc", "all"),
            ("cacc", "cacc"),
            ("cacc", "ordinary"),
            ("ordinary", "all"),
            ("ordinary", "cacc"),
        ]
    }


def test_real_cacc_behind_cacc_is_shorter_than_acc_behind_ordinary(log, micro_con):
    base = {
        "model": "iidm",
        "experiment": "free_road",
        "share": 0.5,
        "n_vehicles": 40,
        "replicates": 8,
        "record_every": 0,
    }
    con = micro_con(MicroConfig(kind="cacc", **base), MicroConfig(kind="acc", **base))
    rows = con.sql(log.sql("discharge_pairs")).to_arrow_table().to_pylist()
    sat = {(r["kind"], r["vtype"], r["leader_vtype"]): r["saturation_headway_s"] for r in rows}
    cacc_cacc = sat[("cacc", "cacc", "cacc")]
    acc_ordinary = sat[("acc", "acc", "ordinary")]
    assert cacc_cacc < acc_ordinary - 0.15
    # a CACC vehicle behind an ordinary one drives as ACC (paper section 4)
    assert sat[("cacc", "cacc", "ordinary")] == pytest.approx(acc_ordinary, abs=0.1)
    # ordinary vehicles keep their own headway whoever leads them
    assert sat[("acc", "ordinary", "all")] > 2.3
