"""queries/intermediate/vehicle_trips.sql, the one parser of depart and arrive events, on a
hand-made log with each case where the two older copies disagreed; run_travel_times.sql builds
on it. Expected values are computed by hand from the events below."""

import pytest

RUN = "s-r000"


def _event(t, kind, veh, vtype="acc", detail=None):
    return {"run_id": RUN, "t": t, "kind": kind, "source": "edge", "veh_id": veh,
            "vtype": vtype, "v": None, "gap": None, "detail": detail}  # fmt: skip


EVENTS = [
    # 1: no route field -> 'none'
    _event(10.0, "depart", 1, "acc", "class=acc;scheduled_s=4"),
    _event(60.0, "arrive", 1, "acc"),
    # 2: no vtype -> 'unknown'
    _event(5.0, "depart", 2, None, "route=B;scheduled_s=5"),
    _event(25.0, "arrive", 2, None),
    # 3: two departs -> the first, with the first one's route and scheduled_s
    _event(8.0, "depart", 3, "ordinary", "route=A;scheduled_s=2"),
    _event(12.0, "depart", 3, "ordinary", "route=B;scheduled_s=11"),
    _event(48.0, "arrive", 3, "ordinary"),
    # 4: two arrives -> the first
    _event(0.0, "depart", 4, "cacc", "route=A;scheduled_s=0"),
    _event(35.0, "arrive", 4, "cacc"),
    _event(30.0, "arrive", 4, "cacc"),
    # 5: 'subroute=' is not the route field; never arrives
    _event(3.0, "depart", 5, "acc", "subroute=X;route=A;scheduled_s=1"),
    # 6: an arrive without a depart is no trip
    _event(40.0, "arrive", 6, "acc"),
    # 7: an empty route -> 'none'
    _event(0.0, "depart", 7, "acc", "route=;scheduled_s=0"),
    _event(10.0, "arrive", 7, "acc"),
]

# veh: (route, vtype, depart_t, arrive_t, travel_s, delay_s), by hand from EVENTS
EXPECTED = {
    1: ("none", "acc", 10.0, 60.0, 50.0, 6.0),
    2: ("B", "unknown", 5.0, 25.0, 20.0, 0.0),
    3: ("A", "ordinary", 8.0, 48.0, 40.0, 6.0),
    4: ("A", "cacc", 0.0, 30.0, 30.0, 0.0),
    5: ("A", "acc", 3.0, None, None, 2.0),
    7: ("none", "acc", 0.0, 10.0, 10.0, 0.0),
}


@pytest.fixture
def con(log):
    return log.connect(log.runs_table([{"run_id": RUN, "simulator": "sumo"}]), EVENTS)


def test_one_row_per_departed_vehicle_by_the_documented_rules(log, con):
    rows = log.query(con, "vehicle_trips")
    got = {
        r["veh_id"]: (r["route"], r["vtype"], r["depart_t"], r["arrive_t"], r["travel_s"],
                      r["delay_s"])
        for r in rows
    }  # fmt: skip
    assert got == EXPECTED
    assert [r["veh_id"] for r in rows] == sorted(EXPECTED)  # one row each, in order


def test_run_travel_times_reads_the_same_trips(log, con):
    rows = {(r["route"], r["vtype"]): r for r in log.query(con, "run_travel_times")}
    pooled = rows[("all", "all")]
    assert (pooled["n_departed"], pooled["n_arrived"]) == (6, 5)
    assert pooled["mean_travel_time_s"] == pytest.approx((50 + 20 + 40 + 30 + 10) / 5)
    assert pooled["mean_insertion_delay_s"] == pytest.approx((6 + 0 + 6 + 0 + 2 + 0) / 6)
    assert rows[("none", "acc")]["n_departed"] == 2  # vehicles 1 and 7
    assert rows[("none", "acc")]["mean_travel_time_s"] == pytest.approx(30.0)
    assert rows[("B", "unknown")]["mean_travel_time_s"] == pytest.approx(20.0)
    assert (rows[("A", "acc")]["n_departed"], rows[("A", "acc")]["n_arrived"]) == (1, 0)
    assert rows[("A", "ordinary")]["mean_insertion_delay_s"] == pytest.approx(6.0)
    assert ("B", "ordinary") not in rows  # vehicle 3's second depart is not a trip
    assert rows[("A", "cacc")]["mean_travel_time_s"] == pytest.approx(30.0)


def test_there_is_one_parser():
    # every other file reads depart/arrive events through vehicle_trips, never the events
    from pipeline.sql.loader import load_queries

    queries = load_queries()
    for sql in queries.views.values():
        if "'depart'" in sql.text and sql.name != "vehicle_trips":
            pytest.fail(f"{sql.label} parses depart events itself")
    assert "vehicle_trips" in queries.views["run_travel_times"].inputs
    assert "events" not in queries.views["run_travel_times"].inputs
