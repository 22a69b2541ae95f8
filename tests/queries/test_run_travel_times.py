"""run_travel_times.sql: per-run travel times and insertion delays from depart/arrive events."""

import pytest


def _trip(run_id, veh, vtype, route, scheduled_s, depart_s, arrive_s):
    base = {
        "run_id": run_id,
        "source": "edge",
        "veh_id": veh,
        "vtype": vtype,
        "v": None,
        "gap": None,
    }
    events = [
        {
            **base,
            "t": depart_s,
            "kind": "depart",
            "detail": f"route={route};class={vtype};scheduled_s={scheduled_s}",
        }
    ]
    if arrive_s is not None:
        events.append(
            {**base, "t": arrive_s, "kind": "arrive", "detail": f"route={route};class={vtype}"}
        )
    return events


def test_known_travel_times(log):
    runs = log.runs_table([{"run_id": "s-r000", "simulator": "sumo"}])
    events = [
        *_trip("s-r000", 1, "ordinary", "A", 0.0, 10.0, 110.0),
        *_trip("s-r000", 2, "acc", "A", 5.0, 12.0, 92.0),
        *_trip("s-r000", 3, "acc", "B", 6.0, 6.0, 56.0),
        *_trip("s-r000", 4, "acc", "B", 7.0, 9.0, None),  # still on the road
    ]
    rows = log.query(log.connect(runs, events), "run_travel_times")
    got = {(r["route"], r["vtype"]): r for r in rows}
    assert set(got) == {
        ("A", "acc"),
        ("A", "ordinary"),
        ("A", "all"),
        ("B", "acc"),
        ("B", "all"),
        ("all", "acc"),
        ("all", "ordinary"),
        ("all", "all"),
    }
    assert got[("A", "all")]["mean_travel_time_s"] == pytest.approx((100.0 + 80.0) / 2)
    assert got[("A", "all")]["mean_insertion_delay_s"] == pytest.approx((10.0 + 7.0) / 2)
    assert (got[("B", "acc")]["n_departed"], got[("B", "acc")]["n_arrived"]) == (2, 1)
    assert got[("B", "acc")]["mean_travel_time_s"] == pytest.approx(50.0)
    assert got[("all", "acc")]["mean_travel_time_s"] == pytest.approx((80.0 + 50.0) / 2)
    assert got[("all", "all")]["n_departed"] == 4
    assert rows[0]["simulator"] == "sumo"


def test_micro_runs_have_no_trips(log):
    con = log.connect(log.runs_table([{"run_id": "m"}]), log.detector_events("m", [1.0, 2.0]))
    assert log.query(con, "run_travel_times") == []
