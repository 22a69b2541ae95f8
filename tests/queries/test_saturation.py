"""saturation.sql: HCM saturation headway, saturation flow and start-up lost time."""

import itertools

import pytest

from pipeline.sql.catalog import connect_tables
from simulators.micro.config import MicroConfig

HEADWAYS_S = [3.0, 2.5, 2.2, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0]


def test_known_answer(log):
    # positions 5+ all 2.0 s: saturation headway 2.0 s, 1800 veh/h; lost time by hand:
    # (3.0 - 2.0) + (2.5 - 2.0) + (2.2 - 2.0) + (2.0 - 2.0) = 1.7 s
    times = log.crossing_times(HEADWAYS_S)
    con = log.connect(log.runs_table([{"run_id": "r1"}]), log.detector_events("r1", times))
    (row,) = log.query(con, "saturation")
    assert row["saturation_headway_s"] == pytest.approx(2.0)
    assert row["saturation_flow_veh_per_h"] == pytest.approx(1800.0)
    assert row["start_up_lost_time_s"] == pytest.approx(1.7)
    assert row["mean_first_headways_s"] == pytest.approx([3.0, 2.5, 2.2, 2.0])
    assert row["n_vehicles"] == 10
    assert row["n_saturated_headways"] == 6
    assert row["n_cycles"] == 1
    assert (row["detector"], row["model"], row["experiment"]) == ("x0", "iidm", "free_road")


def test_tunable_positions(log):
    times = log.crossing_times(HEADWAYS_S)
    con = log.connect(log.runs_table([{"run_id": "r1"}]), log.detector_events("r1", times))
    (row,) = log.query(con, "saturation", lost_time_positions=3)
    assert row["start_up_lost_time_s"] == pytest.approx(1.7)
    (row,) = log.query(con, "saturation", saturation_from_position=3, lost_time_positions=2)
    h_sat = (2.2 + 7 * 2.0) / 8
    assert row["saturation_headway_s"] == pytest.approx(h_sat)
    assert row["start_up_lost_time_s"] == pytest.approx(3.0 + 2.5 - 2 * h_sat)


def test_cycles_are_pooled_per_position(log):
    cycle_1 = [3.0, 2.5, 2.2, 2.0, 2.0, 2.0]
    cycle_2 = [4.0, 3.0, 2.4, 2.2, 2.2, 2.2]
    runs = log.runs_table(
        [{"run_id": "s1", "simulator": "sumo", "count_window_s": None, "duration_s": 3600.0}]
    )
    events = [
        log.signal_event("s1", 0.0, "E1", "G"),
        log.signal_event("s1", 40.0, "E1", "r"),
        log.signal_event("s1", 100.0, "E1", "G"),
        *log.detector_events("s1", log.crossing_times(cycle_1), source="E1"),
        *log.detector_events(
            "s1", log.crossing_times(cycle_2, green_s=100.0), source="E1", first_veh_id=10
        ),
    ]
    (row,) = log.query(log.connect(runs, events), "saturation")
    assert row["n_cycles"] == 2
    assert row["saturation_headway_s"] == pytest.approx(2.1)
    # per-position means 3.5, 2.75, 2.3, 2.1 minus 4 x 2.1
    assert row["start_up_lost_time_s"] == pytest.approx(10.65 - 8.4)


def test_short_queue_has_no_lost_time_or_saturation(log):
    times = log.crossing_times([3.0, 2.5, 2.2])
    con = log.connect(log.runs_table([{"run_id": "r1"}]), log.detector_events("r1", times))
    (row,) = log.query(con, "saturation")
    assert row["saturation_headway_s"] is None
    assert row["saturation_flow_veh_per_h"] is None
    assert row["start_up_lost_time_s"] is None
    assert row["n_saturated_headways"] == 0


def test_one_row_per_run_and_detector(log):
    runs = log.runs_table([{"run_id": "a-r000"}, {"run_id": "a-r001"}])
    events = [
        *log.detector_events("a-r000", log.crossing_times(HEADWAYS_S)),
        *log.detector_events("a-r000", log.crossing_times(HEADWAYS_S, 5.0), source="x100"),
        *log.detector_events("a-r001", log.crossing_times([1.0] * 8)),
    ]
    rows = log.query(log.connect(runs, events), "saturation")
    assert [(r["run_id"], r["detector"]) for r in rows] == [
        ("a-r000", "x0"),
        ("a-r000", "x100"),
        ("a-r001", "x0"),
    ]
    assert rows[1]["mean_first_headways_s"][0] == pytest.approx(8.0)  # timed from green at 0
    assert rows[2]["saturation_flow_veh_per_h"] == pytest.approx(3600.0)


def test_real_ordinary_queue_tends_to_the_equilibrium_headway(log, micro_con):
    # a long, pure-ordinary queue on a free road: once the queue discharges at v_max the
    # headway is tau + (g_min + l) / v_max = 2.05 + 9 / 20 = 2.5 s (paper eq. 2.7)
    configs = [
        MicroConfig(
            model=model,
            experiment="free_road",
            n_vehicles=80,
            duration_s=200.0,
            count_window_s=200.0,
            record_every=0,
        )
        for model in ("gipps", "iidm", "helly")
    ]
    con = micro_con(*configs)
    rows = (
        con.sql(
            "select r.model, avg(h.headway_s) as late_headway_s, count(*) as n from ("
            + log.sql("discharge_headways")
            + ") as h join runs as r using (run_id) where h.position >= 45"
            " group by r.model order by r.model"
        )
        .to_arrow_table()
        .to_pylist()
    )
    assert [r["model"] for r in rows] == ["gipps", "helly", "iidm"]
    for r in rows:
        assert r["n"] >= 30
        assert r["late_headway_s"] == pytest.approx(2.5, abs=0.03), r
    sat = {r["model"]: r for r in con.sql(log.sql("saturation")).to_arrow_table().to_pylist()}
    for model, r in sat.items():
        # the HCM mean over positions 5+ includes the early, faster or slower headways
        assert 2.2 < r["saturation_headway_s"] < 2.6, model
        assert r["saturation_flow_veh_per_h"] == pytest.approx(3600 / r["saturation_headway_s"])


@pytest.fixture(scope="module")
def sumo_con():
    pytest.importorskip("duckdb")
    try:
        from simulators.sumo.config import SumoConfig
        from simulators.sumo.run import simulate
    except ImportError as exc:  # pragma: no cover - SUMO missing
        pytest.skip(f"SUMO simulator not importable: {exc}")
    result = simulate(SumoConfig(duration_s=600.0, max_time_s=900.0, record_every_s=0.0))
    return connect_tables(**result.tables())


def test_real_sumo_cycles_follow_each_lanes_signal(log, sumo_con):
    # the arterial's fixed-time plans (90 s cycle): each stop-bar loop follows the letters of
    # its approach edge in its signal's state (signal events' 'links=')
    rows = sumo_con.sql(log.sql("discharge_headways")).to_arrow_table().to_pylist()
    detectors = {r["detector"] for r in rows}
    assert len(detectors) >= 20
    for detector in detectors:
        mine = [r for r in rows if r["detector"] == detector]
        greens = sorted({r["green_start_s"] for r in mine})
        assert len(greens) >= 4, detector
        for a, b in itertools.pairwise(greens):
            assert (b - a) % 90.0 == pytest.approx(0.0, abs=0.2), detector
        for r in mine:
            assert r["green_start_s"] <= r["t_s"] < r["cycle_end_s"]
            assert r["cycle_end_s"] - r["green_start_s"] < 90.0  # the red ends the cycle
            assert r["headway_s"] <= 10.0
    sat = sumo_con.sql(log.sql("saturation")).to_arrow_table().to_pylist()
    measured = [r["saturation_headway_s"] for r in sat if r["saturation_headway_s"] is not None]
    assert len(measured) >= 20
    # SUMO's IDM with the ordinary type (tau 2.05 s, minGap 4 m) at the 13.9 m/s limit:
    # equilibrium 2.05 + 9 / 13.9 = 2.7 s, longer while the queue is still accelerating
    assert all(2.7 < h < 5.0 for h in measured)
