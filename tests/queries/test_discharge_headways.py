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
    assert rows[0]["case_id"] == "r1"


def test_no_signal_events_means_green_at_the_window_start(log):
    # green at 5 s (the counting window's start): a crossing before it does not count
    times = [4.0, *log.crossing_times(HEADWAYS_S, green_s=5.0)]
    runs = log.runs_table([{"run_id": "cfg-r003", "count_window_start_s": 5.0}])
    con = log.connect(runs, log.detector_events("cfg-r003", times))
    rows = log.query(con, "discharge_headways")
    assert rows[0]["green_start_s"] == 5.0
    assert [r["headway_s"] for r in rows] == pytest.approx(HEADWAYS_S)
    assert rows[0]["case_id"] == "cfg"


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
    runs = log.runs_table(
        [{"run_id": "s1", "simulator": "sumo", "count_window_s": None, "duration_s": 3600.0}]
    )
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
    runs = log.runs_table([{"run_id": "s1", "count_window_s": None, "duration_s": 3600.0}])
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


def test_sumo_lane_letters_of_the_signal_state(log):
    # signal J2 controls links 0-1 (main road lanes) and 2-3 (cross street); each detector's
    # detail names its signal and its lane's link index, so it follows its own letter
    runs = log.runs_table(
        [{"run_id": "s1", "simulator": "sumo", "count_window_s": None, "duration_s": 3600.0}]
    )
    states = [(0.0, "GGrr"), (30.0, "yyrr"), (33.0, "rrGG"), (60.0, "rryy"), (63.0, "GGrr")]
    events = [
        log.signal_event("s1", t, "J2", f"phase={i};state={state};in=m1,c1")
        for i, (t, state) in enumerate(states)
    ]
    main_times = [2.0 + 2.5 * k for k in range(12)] + [31.0, 35.0, 66.0, 68.0]
    main = log.detector_events("s1", main_times, source="e1_m1_0")
    cross_times = [36.0 + 2.0 * k for k in range(13)] + [61.0, 65.0]
    cross = log.detector_events("s1", cross_times, source="e1_c1_0", first_veh_id=100)
    for e in main:
        e["detail"] = "tls=J2;edge=m1;lane=m1_0;links=0"
    for e in cross:
        e["detail"] = "tls=J2;edge=c1;lane=c1_0;links=2"
    rows = log.query(log.connect(runs, [*events, *main, *cross]), "discharge_headways")

    def cycles(detector):
        mine = [r for r in rows if r["detector"] == detector]
        return [
            (
                c,
                mine[0]["green_start_s"] if c == 1 else None,
                [r["t_s"] for r in mine if r["cycle"] == c],
            )
            for c in sorted({r["cycle"] for r in mine})
        ]

    # main road: green 0-30, yellow 30-33 (31.0 counts), red from 33 (35.0 does not)
    main_cycles = cycles("e1_m1_0")
    assert [c for c, _, _ in main_cycles] == [1, 2]
    assert main_cycles[0][2] == main_times[:13]
    assert main_cycles[1][2] == [66.0, 68.0]
    # cross street: green 33-60, yellow 60-63 (61.0 counts), red from 63
    cross_cycles = cycles("e1_c1_0")
    assert cross_cycles == [(1, 33.0, cross_times[:14])]
    assert {r["cycle_end_s"] for r in rows if r["detector"] == "e1_c1_0"} == {63.0}
