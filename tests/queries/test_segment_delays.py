"""queries/intermediate/vehicle_segments.sql and queries/final/segment_delays.sql on a
hand-made trip log: three edges, signal J1 at the end of e2. Free-flow times, delays and
segment shares are computed by hand from the events below."""

import pytest


def _ev(t, kind, source, veh=None, vtype=None, detail=None):
    return {"run_id": "s1", "t": t, "kind": kind, "source": source, "veh_id": veh,
            "vtype": vtype, "v": None, "gap": None, "detail": detail}  # fmt: skip


EVENTS = [
    _ev(0.0, "signal", "J1", detail="phase=0;state=Gr;in=x;links=e2,x9"),
    _ev(0.0, "depart", "e1", 1, "ordinary", "route=A"),
    _ev(10.0, "edge_exit", "e1", 1, "ordinary"), _ev(30.0, "edge_exit", "e2", 1, "ordinary"),
    _ev(40.0, "edge_exit", "e3", 1, "ordinary"), _ev(41.0, "arrive", "e3", 1, "ordinary"),
    _ev(5.0, "depart", "e1", 2, "cacc", "route=A"),
    _ev(13.0, "edge_exit", "e1", 2, "cacc"), _ev(60.0, "edge_exit", "e2", 2, "cacc"),
    _ev(75.0, "edge_exit", "e3", 2, "cacc"), _ev(76.0, "arrive", "e3", 2, "cacc"),
    # vehicle 3 (route B) never arrives: it sets no free-flow time below the others', and
    # segment_delays leaves it out
    _ev(0.0, "depart", "e1", 3, "acc", "route=B"), _ev(20.0, "edge_exit", "e1", 3, "acc"),
]  # fmt: skip


@pytest.fixture
def con(log):
    runs = log.runs_table([{"run_id": "s1", "case_id": "c", "simulator": "sumo",
                            "kind": "cacc", "share": 0.5}])  # fmt: skip
    return log.connect(runs, EVENTS)


def test_segment_times_free_flow_and_next_signal(log, con):
    got = {(r["veh_id"], r["edge"]): (r["segment_s"], r["free_flow_s"], r["delay_s"],
           r["next_signal"]) for r in log.query(con, "vehicle_segments")}  # fmt: skip
    assert got == {
        (1, "e1"): (10.0, 8.0, 2.0, "J1"), (1, "e2"): (20.0, 20.0, 0.0, "J1"),
        (1, "e3"): (10.0, 10.0, 0.0, "none"),
        (2, "e1"): (8.0, 8.0, 0.0, "J1"), (2, "e2"): (47.0, 20.0, 27.0, "J1"),
        (2, "e3"): (15.0, 10.0, 5.0, "none"),
        (3, "e1"): (20.0, 8.0, 12.0, "none"),  # it never left e2, J1's approach
    }  # fmt: skip


def test_delay_by_segment_and_class(log, con):
    got = {(r["vtype"], r["segment"]): (r["n_veh"], r["time_per_veh_s"], r["delay_per_veh_s"],
           r["delay_share"], r["edges"], r["approach"])
           for r in log.query(con, "segment_delays")}  # fmt: skip
    assert got == {
        ("all", "J1"): (2, 42.5, 14.5, pytest.approx(0.853), "e1,e2", "e2"),
        ("all", "none"): (2, 12.5, 2.5, pytest.approx(0.147), "e3", None),
        ("cacc", "J1"): (1, 55.0, 27.0, pytest.approx(0.844), "e1,e2", "e2"),
        ("cacc", "none"): (1, 15.0, 5.0, pytest.approx(0.156), "e3", None),
        ("ordinary", "J1"): (1, 30.0, 2.0, 1.0, "e1,e2", "e2"),
        ("ordinary", "none"): (1, 10.0, 0.0, 0.0, "e3", None),
    }


def test_the_approach_is_the_one_most_vehicles_leave(log):
    """Route A reaches J1 by two approaches: vehicles 1 and 2 by z2, vehicle 3 by b2 (first
    in text order): the segment's approach is z2."""

    def trip(veh, first, approach, t0):
        return [
            _ev(t0, "depart", first, veh, "ordinary", "route=A"),
            _ev(t0 + 10, "edge_exit", first, veh, "ordinary"),
            _ev(t0 + 30, "edge_exit", approach, veh, "ordinary"),
            _ev(t0 + 31, "arrive", approach, veh, "ordinary"),
        ]

    events = [
        _ev(0.0, "signal", "J1", detail="phase=0;state=GG;in=x;links=z2,b2"),
        *trip(1, "z1", "z2", 0.0), *trip(2, "z1", "z2", 5.0), *trip(3, "b1", "b2", 0.0),
    ]  # fmt: skip
    runs = log.runs_table([{"run_id": "s1", "case_id": "c", "simulator": "sumo",
                            "kind": "acc", "share": 0.0}])  # fmt: skip
    rows = log.query(log.connect(runs, events), "segment_delays")
    got = {(r["vtype"], r["segment"]): r["approach"] for r in rows}
    assert got[("all", "J1")] == "z2" and got[("ordinary", "J1")] == "z2"
