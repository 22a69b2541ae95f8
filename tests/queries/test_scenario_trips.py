"""The travel-time tables on any SUMO scenario: vehicle_trips.sql's fields of the depart
detail (old batches without the new keys, new ones with them), route_trips.sql's grouping
(labelled routes, O-D, all vehicles) and classes, and the tables built on them
(route_travel_times, paired_travel_times, travel_time_spread), on hand-made logs. Every
expected value is computed by hand from the events below."""

from __future__ import annotations

import json

import pytest

# an old-format batch of the labelled arterial (routes A/B): no vtype_id, vclass, from, to...
OLD = "old-r000"
# a user's scenario without labelled routes (route=other), new-format details
NEW0, NEW1 = "new0-r000", "new1-r000"  # 0 % and 50 % ACC, seed 1 each


def _depart(run, t, veh, vtype, detail):
    return {"run_id": run, "t": t, "kind": "depart", "source": "e", "veh_id": veh,
            "vtype": vtype, "v": 0.0, "gap": None, "detail": detail}  # fmt: skip


def _arrive(run, t, veh, vtype):
    return {"run_id": run, "t": t, "kind": "arrive", "source": "e", "veh_id": veh,
            "vtype": vtype, "v": None, "gap": None, "detail": None}  # fmt: skip


def _new(route_id, vtype_id, vclass, frm, to, length_m, sumo_id, scheduled_s):
    return (f"route=other;class=x;scheduled_s={scheduled_s};sumo_id={sumo_id};"
            f"vtype_id={vtype_id};vclass={vclass};route_id={route_id};from={frm};to={to};"
            f"length_m={length_m}")  # fmt: skip


BUS = _new("r1", "bus%3Bline%3D7", "bus", "e1", "e9", 12, "f.1", 1)
EVENTS = [
    # OLD: the detail of batches written before the new keys (SUMO stamps one step late: 0.1 s)
    _depart(OLD, 10.1, 1, "ordinary", "route=A;class=ordinary;scheduled_s=10.00;sumo_id=a.1"),
    _arrive(OLD, 110.1, 1, "ordinary"),
    _depart(OLD, 20.1, 2, "acc", "route=B;class=acc;scheduled_s=15.00;sumo_id=b.1"),
    _arrive(OLD, 220.1, 2, "acc"),
    _depart(OLD, 5.1, 3, "ordinary", "route=other;class=ordinary;scheduled_s=5.00;sumo_id=o.1"),
    _arrive(OLD, 55.1, 3, "ordinary"),
    # NEW0 (0 %): a car on a named route, a bus whose vType id holds ';' and '=' (encoded),
    # a truck on a trip (empty route_id)
    _depart(NEW0, 0.1, 1, "ordinary", _new("r1", "car", "passenger", "e1", "e9", 5, "f.0", 0)),
    _arrive(NEW0, 100.1, 1, "ordinary"),
    _depart(NEW0, 2.1, 2, "ordinary", BUS),
    _arrive(NEW0, 202.1, 2, "ordinary"),
    _depart(NEW0, 4.1, 3, "ordinary", _new("", "truck", "truck", "e2", "e8", 7.5, "t%25.0", 4)),
    _arrive(NEW0, 154.1, 3, "ordinary"),
    # NEW1 (50 % ACC, same seed): the car is equipped; the truck never arrives
    _depart(NEW1, 0.1, 1, "acc", _new("r1", "car", "passenger", "e1", "e9", 5, "f.0", 0)),
    _arrive(NEW1, 80.1, 1, "acc"),
    _depart(NEW1, 2.1, 2, "ordinary", BUS),
    _arrive(NEW1, 192.1, 2, "ordinary"),
    _depart(NEW1, 4.1, 3, "ordinary", _new("", "truck", "truck", "e2", "e8", 7.5, "t%25.0", 4)),
]

CONFIG = json.dumps({"step_length_s": 0.1, "duration_s": 600.0, "platoon_links": "none"})


@pytest.fixture
def con(log):
    runs = log.runs_table([
        {"run_id": OLD, "simulator": "sumo", "scenario": "arterial", "kind": "acc",
         "share": 0.5, "seed": 1, "config_json": CONFIG},
        {"run_id": NEW0, "simulator": "sumo", "scenario": "city", "kind": "acc", "share": 0.0,
         "seed": 1, "config_json": CONFIG},
        {"run_id": NEW1, "simulator": "sumo", "scenario": "city", "kind": "acc", "share": 0.5,
         "seed": 1, "config_json": CONFIG},
    ])  # fmt: skip
    return log.connect(runs, EVENTS)


NEW_FIELDS = ("vtype_id", "vclass", "route_id", "from_edge", "to_edge", "length_m", "sumo_id")


def test_old_details_give_nulls_new_ones_their_decoded_values(log, con):
    rows = {(r["run_id"], r["veh_id"]): r for r in log.query(con, "vehicle_trips")}
    assert len(rows) == 9
    old = rows[(OLD, 2)]
    assert (old["route"], old["vtype"], old["class"]) == ("B", "acc", "equipped")
    assert [old[f] for f in NEW_FIELDS] == [None] * 6 + ["b.1"]
    assert old["travel_s"] == pytest.approx(200.0)
    assert old["delay_s"] == pytest.approx(5.0)  # 20.1 - 0.1 (the stamp) - 15
    bus = rows[(NEW0, 2)]
    assert [bus[f] for f in NEW_FIELDS] == ["bus;line=7", "bus", "r1", "e1", "e9", 12.0, "f.1"]
    truck = rows[(NEW0, 3)]
    assert (truck["route_id"], truck["length_m"], truck["sumo_id"]) == (None, 7.5, "t%.0")
    assert rows[(NEW1, 1)]["class"] == "equipped"
    assert rows[(NEW1, 3)]["arrive_t"] is None


def test_auto_grouping_labelled_routes_where_there_are_labels_else_all(log, con):
    rows = log.query(con, "route_trips")
    old = sorted((r["veh_id"], r["route"], r["class"]) for r in rows if r["run_id"] == OLD)
    # vehicle 3 is on no labelled route: left out; old batches have no vclass/vtype classes
    assert old == [(1, "A", "all"), (1, "A", "ordinary"), (2, "B", "all"), (2, "B", "equipped")]
    new0 = {(r["veh_id"], r["class"]): r["route"] for r in rows if r["run_id"] == NEW0}
    assert set(new0.values()) == {"all"}
    assert sorted(c for v, c in new0 if v == 2) == ["all", "ordinary", "vclass:bus",
                                                    "vtype:bus;line=7"]  # fmt: skip
    assert not any(r["run_id"] == NEW1 and r["veh_id"] == 3 for r in rows)  # not arrived


def test_od_and_no_grouping(log, con):
    od = log.query(con, "route_trips", trip_grouping="od")
    got = {(r["run_id"], r["veh_id"]): r["route"] for r in od if r["class"] == "all"}
    assert got == {(OLD, 1): "none", (OLD, 2): "none", (OLD, 3): "none",
                   (NEW0, 1): "e1>e9", (NEW0, 2): "e1>e9", (NEW0, 3): "e2>e8",
                   (NEW1, 1): "e1>e9", (NEW1, 2): "e1>e9"}  # fmt: skip
    none = log.query(con, "route_trips", trip_grouping="none")
    assert {r["route"] for r in none} == {"all"}
    assert sum(1 for r in none if r["class"] == "all") == 8  # every arrived vehicle
    with pytest.raises(Exception, match="trip_grouping must be"):
        log.query(con, "route_trips", trip_grouping="lanes")


def test_route_travel_times_all_vehicles_and_per_class(log, con):
    rows = {(r["scenario"], r["share_pct"], r["route"], r["class"]): r
            for r in log.query(con, "route_travel_times")}  # fmt: skip
    # city 0 %: car 100, bus 200, truck 150 s
    assert rows[("city", 0, "all", "all")]["acc_s"] == pytest.approx(150.0)
    assert rows[("city", 0, "all", "all")]["cacc_s"] == pytest.approx(150.0)  # share 0: both
    assert rows[("city", 0, "all", "vclass:truck")]["acc_s"] == pytest.approx(150.0)
    # city 50 %: equipped car 80; ordinary bus 190 (the truck never arrives)
    half = {c: r for (s, p, route, c), r in rows.items() if s == "city" and p == 50}
    assert half["equipped"]["acc_s"] == pytest.approx(80.0)
    assert half["equipped"]["cacc_s"] is None  # an ACC run
    assert half["ordinary"]["acc_s"] == pytest.approx(190.0)
    assert half["all"]["acc_s"] == pytest.approx(135.0)
    assert half["vtype:car"]["acc_s"] == pytest.approx(80.0)
    assert half["vtype:bus;line=7"]["acc_delay_s"] == pytest.approx(1.0)  # 2.1 - 0.1 - 1
    assert half["all"]["vehicles_per_run"] == pytest.approx(2.0)
    # the paper's layout has only the labelled routes A and B
    table6 = log.query(con, "travel_times")
    assert {r["scenario"] for r in table6} == {"arterial"}
    got = {r["class"]: (r["a_acc_s"], r["b_acc_s"], r["n_runs_acc"]) for r in table6}
    assert got == {"ordinary": (100.0, None, 1), "equipped": (None, 200.0, 1),
                   "all": (100.0, 200.0, 1)}  # fmt: skip


def test_paired_differences_and_spread_on_an_unlabelled_scenario(log, con):
    paired = {(r["comparison"], r["route"], r["class"]): r
              for r in log.query(con, "paired_travel_times")}  # fmt: skip
    # ACC 50 % minus 0 %, seed 1: all (80 + 190) / 2 - (100 + 200 + 150) / 3 = -15
    assert paired[("acc_vs_0", "all", "all")]["diff_s"] == pytest.approx(-15.0)
    assert paired[("acc_vs_0", "all", "vclass:bus")]["diff_s"] == pytest.approx(-10.0)
    # equipped minus ordinary within the 50 % run: 80 - 190
    assert paired[("equipped_vs_ordinary", "all", "acc")]["diff_s"] == pytest.approx(-110.0)
    spread = {(r["share_pct"], r["route"], r["class"]): r
              for r in log.query(con, "travel_time_spread") if r["scenario"] == "city"}  # fmt: skip
    cell = spread[(50, "all", "all")]
    assert (cell["n_runs"], cell["mean_s"], cell["sd_s"], cell["links"]) == (1, 135.0, None,
                                                                             "none")  # fmt: skip


def test_a_scenarios_own_route_ids_are_no_grouping(log):
    """Without an acclab.json a vehicle on a named route carries route=<its route id>: auto
    reports all vehicles (the trip too); 'route' groups by those ids and leaves the trip out."""
    run = "named-r000"
    named = _new("r9", "car", "passenger", "a", "b", 5, "c.0", 0).replace("=other", "=r9")
    events = [
        _depart(run, 0.1, 1, "ordinary", named),
        _arrive(run, 50.1, 1, "ordinary"),
        _depart(run, 0.1, 2, "ordinary", _new("", "car", "passenger", "a", "c", 5, "t.0", 0)),
        _arrive(run, 70.1, 2, "ordinary"),
    ]
    runs = log.runs_table([{"run_id": run, "simulator": "sumo", "scenario": "named",
                            "config_json": CONFIG}])  # fmt: skip
    con = log.connect(runs, events)
    auto = {r["veh_id"]: r["route"] for r in log.query(con, "route_trips") if r["class"] == "all"}
    assert auto == {1: "all", 2: "all"}
    by_route = log.query(con, "route_trips", trip_grouping="route")
    assert {(r["veh_id"], r["route"]) for r in by_route} == {(1, "r9")}
