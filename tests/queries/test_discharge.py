"""discharge.sql: mean headway by queue position across the runs of a config."""

import pytest

from simulators.micro.config import MicroConfig


def test_positions_averaged_over_replicates(log):
    runs = log.runs_table(
        [
            {"run_id": "cfg-r000", "replicate": 0},
            {"run_id": "cfg-r001", "replicate": 1},
            {"run_id": "other-r000", "model": "gipps"},
        ]
    )
    events = [
        *log.detector_events("cfg-r000", log.crossing_times([0.0, 4.0, 2.0]), ["acc"] * 3),
        *log.detector_events("cfg-r001", log.crossing_times([0.0, 5.0, 3.0, 2.0])),
        *log.detector_events("other-r000", log.crossing_times([1.0, 1.0])),
    ]
    rows = log.query(log.connect(runs, events), "discharge")
    cfg = [r for r in rows if r["case_id"] == "cfg"]
    assert [r["position"] for r in cfg] == [1, 2, 3, 4]
    assert [r["n_runs"] for r in cfg] == [2, 2, 2, 1]
    assert [r["mean_headway_s"] for r in cfg] == pytest.approx([0.0, 4.5, 2.5, 2.0])
    assert cfg[1]["sd_headway_s"] == pytest.approx(0.5**0.5)
    assert (cfg[1]["min_headway_s"], cfg[1]["max_headway_s"]) == (4.0, 5.0)
    assert cfg[2]["mean_time_since_green_s"] == pytest.approx((6.0 + 8.0) / 2)
    assert cfg[1]["flow_veh_per_h"] == pytest.approx(3600 / 4.5)
    assert cfg[0]["flow_veh_per_h"] is None  # a zero headway has no flow
    assert [r["share_equipped"] for r in cfg] == pytest.approx([0.5, 0.5, 0.5, 0.0])
    assert cfg[0]["model"] == "iidm"
    other = [r for r in rows if r["case_id"] == "other"]
    assert [(r["model"], r["mean_headway_s"]) for r in other] == [("gipps", 1.0), ("gipps", 1.0)]
    # sorted by the descriptors first: gipps before iidm
    assert rows[0]["case_id"] == "other"


def test_real_positions_show_the_start_up(log, micro_con):
    con = micro_con(MicroConfig(model="iidm", experiment="free_road", n_vehicles=40))
    rows = con.sql(log.sql("discharge")).to_arrow_table().to_pylist()
    headways = [r["mean_headway_s"] for r in rows]
    # the head starts with its front on the detector: it crosses at green (0 s); the second
    # vehicle needs to cover its own length plus g_min from standstill, the longest headway
    assert headways[0] == pytest.approx(0.0, abs=1e-9)
    assert headways[1] == max(headways)
    assert all(2.0 < h < 3.5 for h in headways[2:])
    assert rows[-1]["mean_time_since_green_s"] < 60.0
