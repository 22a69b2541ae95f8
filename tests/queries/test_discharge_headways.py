"""discharge_headways.sql: queue positions and headways after green, on constructed logs."""

import pytest

HEADWAYS_S = [3.0, 2.5, 2.2, 2.0, 2.0, 2.0, 2.0, 2.0]


def test_positions_and_headways_from_green(log):
    times = log.crossing_times(HEADWAYS_S)
    con = log.connect(log.runs_table([{"run_id": "r1"}]), log.detector_events("r1", times))
    rows = log.query(con, "discharge_headways")
    assert [r["position"] for r in rows] == list(range(1, 9))
    assert [r["headway_s"] for r in rows] == pytest.approx(HEADWAYS_S)
    assert [r["time_since_green_s"] for r in rows] == pytest.approx(times)
    assert {r["cycle"] for r in rows} == {1}
    assert rows[0]["green_start_s"] == 0.0
    assert rows[0]["cycle_end_s"] == 60.0
    assert rows[0]["config_id"] == "r1"


def test_no_signal_events_means_green_at_the_window_start(log):
    # green at 5 s (the counting window's start): a crossing before it does not count
    times = [4.0, *log.crossing_times(HEADWAYS_S, green_s=5.0)]
    runs = log.runs_table([{"run_id": "cfg-r003", "count_window_start_s": 5.0}])
    con = log.connect(runs, log.detector_events("cfg-r003", times))
    rows = log.query(con, "discharge_headways")
    assert rows[0]["green_start_s"] == 5.0
    assert [r["headway_s"] for r in rows] == pytest.approx(HEADWAYS_S)
    assert rows[0]["config_id"] == "cfg"


def test_counting_window_end_is_exclusive(log):
    runs = log.runs_table([{"run_id": "r1", "count_window_s": 10.0}])
    con = log.connect(runs, log.detector_events("r1", [2.0, 6.0, 9.999, 10.0, 12.0]))
    rows = log.query(con, "discharge_headways")
    assert [r["t_s"] for r in rows] == [2.0, 6.0, 9.999]


def test_discharge_ends_at_the_first_long_headway(log):
    times = log.crossing_times([3.0, 2.5, 2.2, 12.0, 2.0])
    con = log.connect(log.runs_table([{"run_id": "r1"}]), log.detector_events("r1", times))
    assert len(log.query(con, "discharge_headways")) == 3
    assert len(log.query(con, "discharge_headways", discharge_max_headway_s=15.0)) == 5


def test_leader_vtype_is_the_previous_crossing(log):
    times = log.crossing_times([1.0, 2.0, 2.0, 2.0])
    vtypes = ["cacc", "ordinary", "acc", "cacc"]
    con = log.connect(log.runs_table([{"run_id": "r1"}]), log.detector_events("r1", times, vtypes))
    rows = log.query(con, "discharge_headways")
    assert [(r["vtype"], r["leader_vtype"]) for r in rows] == [
        ("cacc", "none"),
        ("ordinary", "cacc"),
        ("acc", "ordinary"),
        ("cacc", "acc"),
    ]


def test_signal_cycles_per_detector(log):
    # SUMO-like: the loop 'E1' has its own signal stream; green 0-7, yellow 7-10, red 10-60,
    # green again 60-90. Yellow crossings count, red ones do not; positions restart per cycle.
    runs = log.runs_table([{"run_id": "s1", "simulator": "sumo", "count_window_s": None}])
    events = [
        log.signal_event("s1", 0.0, "E1", "G"),
        log.signal_event("s1", 7.0, "E1", "y"),
        log.signal_event("s1", 10.0, "E1", "r"),
        log.signal_event("s1", 60.0, "E1", "g"),
        log.signal_event("s1", 90.0, "E1", "r"),
        *log.detector_events("s1", [3.0, 5.5, 8.0, 11.0], source="E1"),
        *log.detector_events("s1", [64.0, 66.0], source="E1", first_veh_id=10),
    ]
    rows = log.query(log.connect(runs, events), "discharge_headways")
    assert [(r["cycle"], r["position"], r["t_s"]) for r in rows] == [
        (1, 1, 3.0),
        (1, 2, 5.5),
        (1, 3, 8.0),
        (2, 1, 64.0),
        (2, 2, 66.0),
    ]
    assert [r["headway_s"] for r in rows] == pytest.approx([3.0, 2.5, 2.5, 4.0, 2.0])
    assert [r["cycle_end_s"] for r in rows] == [10.0, 10.0, 10.0, 90.0, 90.0]


def test_long_gap_in_a_cycle_cuts_it(log):
    runs = log.runs_table([{"run_id": "s1", "count_window_s": None}])
    events = [
        log.signal_event("s1", 0.0, "E1", "green"),
        *log.detector_events("s1", [3.0, 5.5, 28.0], source="E1"),
    ]
    rows = log.query(log.connect(runs, events), "discharge_headways")
    assert [r["t_s"] for r in rows] == [3.0, 5.5]  # 22.5 s > 10 s: the queue had gone


def test_main_signal_fallback_and_unsignalled_detectors(log):
    # micro-like: one 'signal_1' stream; detectors x0 and x150 follow it. In a run with
    # signal events but neither its own stream nor the main signal, a detector has no rows.
    runs = log.runs_table([{"run_id": "m1"}, {"run_id": "s1"}])
    events = [
        log.signal_event("m1", 2.0, "signal_1", "green"),
        log.signal_event("m1", 0.0, "signal_2", "red"),
        *log.detector_events("m1", [2.0, 6.0]),
        *log.detector_events("m1", [9.0, 12.0], source="x150"),
        log.signal_event("s1", 0.0, "tls_A", "GGrr"),
        *log.detector_events("s1", [3.0, 5.0], source="advance_7"),
    ]
    rows = log.query(log.connect(runs, events), "discharge_headways")
    assert {r["run_id"] for r in rows} == {"m1"}
    x0 = [r for r in rows if r["detector"] == "x0"]
    assert [r["headway_s"] for r in x0] == pytest.approx([0.0, 4.0])
    x150 = [r for r in rows if r["detector"] == "x150"]
    assert [r["headway_s"] for r in x150] == pytest.approx([7.0, 3.0])
    other = log.query(log.connect(runs, events), "discharge_headways", discharge_signal="tls_A")
    assert {r["detector"] for r in other} == {"advance_7"}
