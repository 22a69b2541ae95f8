"""The controller-log views and measures on hand-made logs, against answers worked by hand:
the Indiana mapping of micro signals and detectors, a split failure at the thresholds, the
discharge of a queue over a presence detector, and the PCD's projected arrivals."""

from __future__ import annotations

from typing import Any

import pytest

RUN = "hires-test-r000"


def ev(t: float, kind: str, source: str, detail: str | None = None, **extra: Any) -> dict:
    return {"run_id": RUN, "t": t, "kind": kind, "source": source, "detail": detail, **extra}


def phase(t: float, state: str, p: int = 2) -> dict:
    return ev(t, "phase", "D1", f"phase={p};state={state}")


def det(t: float, on: bool, channel: int = 5) -> dict:
    return ev(t, "detector_on" if on else "detector_off", str(channel))


def config(channel: int, function: str, p: int = 2, distance: str = "") -> dict:
    return ev(0.0, "detector_config", str(channel),
              f"device=D1;channel={channel};phase={p};function={function};lane=;"
              f"distance_m={distance}")  # fmt: skip


def hires_runs(log):
    return log.runs_table([{"run_id": RUN, "simulator": "hires", "scenario": "D1",
                            "config_json": '{"origin":"2024-04-15T00:00:00"}'}])  # fmt: skip


def cycle(t0: float, green_s: float, yellow_s: float = 4.0, clearance_s: float = 2.0) -> list:
    return [phase(t0, "green"), phase(t0 + green_s, "yellow"),
            phase(t0 + green_s + yellow_s, "red_clearance"),
            phase(t0 + green_s + yellow_s + clearance_s, "red")]  # fmt: skip


def test_micro_signal_and_detector_in_the_indiana_codes(log):
    runs = log.runs_table([{"run_id": "m-r000", "simulator": "micro"}])
    events = [
        {"run_id": "m-r000", "t": 0.0, "kind": "signal", "source": "signal_1", "detail": "green"},
        {"run_id": "m-r000", "t": 30.0, "kind": "signal", "source": "signal_1", "detail": "red"},
        *log.detector_events("m-r000", [1.0, 2.5]),
    ]
    con = log.connect(runs, events)
    rows = [(r["device"], r["t_s"], r["event_id"], r["parameter"])
            for r in log.query(con, "hires_events")]  # fmt: skip
    assert rows == [
        ("signal_1", 0.0, 1, 2), ("signal_1", 1.0, 81, 1), ("signal_1", 1.0, 82, 1),
        ("signal_1", 2.5, 81, 1), ("signal_1", 2.5, 82, 1),
        ("signal_1", 30.0, 8, 2), ("signal_1", 30.0, 10, 2), ("signal_1", 30.0, 11, 2),
    ]  # fmt: skip
    (cfg,) = log.query(con, "detector_config")
    assert (cfg["device"], cfg["channel"], cfg["phase"], cfg["function"]) == (
        "signal_1",
        1,
        2,
        "stop_bar_count",
    )


def split_failure_log() -> list:
    # cycle 1: green 0-30, yellow 30-34, red clearance 34-36, next green 60.
    # The detector is on from -5 to 27 (27 of 30 s of green: 0.9) and from 35 to 39.5
    # (4 of the 5 s after the begin red clearance at 34: 0.8).
    return [
        config(5, "stop_bar_presence"),
        det(-5.0, True), *cycle(0.0, 30.0), det(27.0, False), det(35.0, True), det(39.5, False),
        *cycle(60.0, 30.0), phase(120.0, "green"),
    ]  # fmt: skip


def test_split_failure_worked_by_hand(log):
    con = log.connect(hires_runs(log), split_failure_log())
    first, second = log.query(con, "split_failures")
    assert first["green_s"] == pytest.approx(30.0)
    assert first["green_occupancy"] == pytest.approx(0.9)
    assert first["red_occupancy"] == pytest.approx(0.8)
    assert first["split_failure"] is True
    assert first["t_s"] == pytest.approx(39.0)  # the end of the red window
    assert (second["green_occupancy"], second["red_occupancy"]) == (0.0, 0.0)
    assert second["split_failure"] is False


def test_split_failure_tunables(log):
    con = log.connect(hires_runs(log), split_failure_log())
    # a 4 s red window (34-38) is occupied 3 s: 0.75 < 0.80
    first = log.query(con, "split_failures", split_failure_red_s=4)[0]
    assert first["red_occupancy"] == pytest.approx(0.75) and first["split_failure"] is False
    first = log.query(con, "split_failures", split_failure_red_threshold=0.7,
                      split_failure_red_s=4)[0]  # fmt: skip
    assert first["split_failure"] is True
    first = log.query(con, "split_failures", split_failure_green_threshold=0.95)[0]
    assert first["split_failure"] is False


def test_splits_and_cycle_length(log):
    con = log.connect(hires_runs(log), split_failure_log())
    rows = log.query(con, "splits")
    assert [(r["green_s"], r["yellow_s"], r["red_clearance_s"], r["split_s"], r["red_s"],
             r["cycle_length_s"]) for r in rows] == [
        (30.0, 4.0, 2.0, 36.0, 24.0, 60.0), (30.0, 4.0, 2.0, 36.0, 24.0, 60.0)]  # fmt: skip
    (bin_row,) = log.query(con, "cycle_length")
    assert (bin_row["n_cycles"], bin_row["mean_cycle_length_s"]) == (2, 60.0)


# a queue stands on the stop-bar detector at the begin green (0); its vehicles leave the
# detection zone at these times (each next one enters 0.5 s after the last left); then a
# vehicle 16 s later, after the queue has gone
OFF_TIMES = [3.0, 5.5, 7.6, 9.7, 11.8, 13.9]


def discharge_log() -> list:
    events = [config(5, "stop_bar_presence"), det(-10.0, True), *cycle(0.0, 40.0),
              phase(80.0, "green")]  # fmt: skip
    for t in OFF_TIMES:
        events += [det(t, False), det(t + 0.5, True)]
    events += [det(30.0, False)]
    return events


def test_discharge_headways_over_a_presence_detector(log):
    con = log.connect(hires_runs(log), discharge_log())
    rows = log.query(con, "hires_discharge")
    assert [r["position"] for r in rows] == [1, 2, 3, 4, 5, 6]  # the 16.1 s gap ends it
    assert [r["headway_s"] for r in rows] == pytest.approx([3.0, 2.5, 2.1, 2.1, 2.1, 2.1])
    (sat,) = log.query(con, "hires_saturation")
    assert sat["saturation_headway_s"] == pytest.approx(2.1)
    assert sat["saturation_flow_veh_per_h"] == pytest.approx(3600 / 2.1)
    # (3.0 + 2.5 + 2.1 + 2.1) - 4 * 2.1
    assert sat["start_up_lost_time_s"] == pytest.approx(1.3)
    (table,) = log.query(con, "saturation_comparison")
    assert table["saturation_headway_s"] == pytest.approx(2.1)
    assert table["method"] == "stop-bar presence"


def test_an_unqueued_green_gives_no_discharge(log):
    events = [e for e in discharge_log() if not (e["kind"] == "detector_on" and e["t"] < 0)]
    con = log.connect(hires_runs(log), events)
    assert log.query(con, "hires_discharge") == []


def test_pcd_projects_advance_arrivals_to_the_stop_bar(log):
    # advance detector 134 m upstream at 13.4 m/s: 10 s to the stop bar. Cycles start at the
    # begin red clearance: 34 (green 60-90), 94 (green 120-150), 154 (only the next red).
    events = [config(9, "advance_count", distance="134.0"), *cycle(0.0, 30.0),
              *cycle(60.0, 30.0), *cycle(120.0, 30.0), phase(180.0, "green"),
              phase(210.0, "yellow"), ev(40.0, "detector_on", "9"), ev(55.0, "detector_on", "9"),
              ev(85.0, "detector_on", "9")]  # fmt: skip
    con = log.connect(hires_runs(log), events)
    arrivals = log.query(con, "pcd_arrivals")
    # 50 s: red (16 s into the cycle of 34); 65 s: green; 95 s: 1 s into the cycle of 94
    assert [(a["t_s"], a["time_in_cycle_s"], a["on_green"]) for a in arrivals] == [
        (50.0, 16.0, False), (65.0, 31.0, True), (95.0, 1.0, False)]  # fmt: skip
    cycles = log.query(con, "pcd_cycles")
    assert [(c["cycle_start_s"], c["green_offset_s"], c["yellow_offset_s"],
             c["cycle_length_s"]) for c in cycles] == [(34.0, 26.0, 56.0, 60.0),
                                                        (94.0, 26.0, 56.0, 60.0)]  # fmt: skip
    (summary,) = log.query(con, "pcd")
    assert (summary["arrivals"], summary["arrivals_on_green"]) == (3, 1)
    (aog,) = [r for r in log.query(con, "arrivals_on_green") if r["arrivals"]]
    assert (aog["arrivals"], aog["arrivals_on_green"]) == (3, 1)
    # green 0-30, 60-90, 120-150, 180-210 in the first 15-minute bin: 120 s of 900
    assert aog["green_ratio"] == pytest.approx(120 / 900)
    assert aog["platoon_ratio"] == pytest.approx((1 / 3) / (120 / 900))
    shifted = log.query(con, "pcd_arrivals", aog_speed_m_per_s=26.8)  # 5 s
    assert [a["t_s"] for a in shifted] == [45.0, 60.0, 90.0]


def test_actuations_and_terminations_in_bins(log):
    events = [det(10.0, True), det(899.0, True), det(900.0, True),
              ev(5.0, "phase_end", "D1", "phase=2;reason=max_out")]  # fmt: skip
    con = log.connect(hires_runs(log), events)
    counts = [(str(r["bin_start"]), r["detector"], r["actuations"])
              for r in log.query(con, "actuations")]  # fmt: skip
    assert counts == [("2024-04-15 00:00:00", 5, 2), ("2024-04-15 00:15:00", 5, 1)]
    (term,) = log.query(con, "terminations")
    assert (term["phase"], term["termination"], term["terminations"]) == (2, "max_out", 1)


def test_signal_performance_per_hour(log):
    # the run lasts 60 s (duration_s): one split failure in 1/60 h is 60 per hour
    con = log.connect(hires_runs(log), split_failure_log())
    (row,) = log.query(con, "signal_performance")
    assert (row["device"], row["phase"], row["n_cycles"], row["split_failures"]) == ("D1", 2, 2, 1)
    assert row["split_failures_per_hour"] == pytest.approx(60.0)
    assert row["arrivals"] == 0 and row["percent_aog"] is None  # no advance detector


def test_saturation_comparison_function_sets_the_tunables(log):
    from pipeline.analysis.hires import saturation_comparison

    con = log.connect(hires_runs(log), discharge_log())
    (row,) = saturation_comparison(con).to_pylist()
    assert row["saturation_headway_s"] == pytest.approx(2.1)
    # a queue ends at the first headway above 2.2 s: position 1 (3.0 s) ends it at once
    assert saturation_comparison(con, presence_max_headway_s=2.2).num_rows == 0
    (row,) = saturation_comparison(con, saturation_from_position=3,
                                   lost_time_positions=2).to_pylist()  # fmt: skip
    assert row["saturation_headway_s"] == pytest.approx(2.1)
    assert row["start_up_lost_time_s"] == pytest.approx(3.0 + 2.5 - 2 * 2.1)
