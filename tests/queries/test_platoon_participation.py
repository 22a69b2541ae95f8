"""queries/final/platoon_participation.sql on hand-made platoon events: a case with an
explicit edge list and a case with the keyword links (the join edges stand for them).
Expected values are counted by hand from the events below."""

import json

import pytest


def _ev(run, t, kind, source, veh=None, vtype="cacc", detail=None):
    return {"run_id": run, "t": t, "kind": kind, "source": source, "veh_id": veh,
            "vtype": vtype if veh is not None else None, "v": None, "gap": None,
            "detail": detail}  # fmt: skip


EVENTS = [
    # case e (links L1, L2): vehicles 1-5 CACC, 6 ordinary
    *[_ev("e1", 0.0, "depart", "x", v, detail="route=A") for v in range(1, 6)],
    _ev("e1", 0.0, "depart", "x", 6, "ordinary", detail="route=A"),
    _ev("e1", 10.0, "platoon_join", "7", 1, detail="role=leader;edge=L1"),
    _ev("e1", 10.0, "platoon_join", "7", 2, detail="role=follower;edge=L1"),
    _ev("e1", 20.0, "platoon_join", "7", 3, detail="role=follower;edge=L2"),
    _ev("e1", 30.0, "platoon_leave", "7", 2, detail="reason=edge"),  # 2: 20 s as follower
    # platoon 9 forms on X, no platoon link: not counted
    _ev("e1", 15.0, "platoon_join", "9", 5, detail="role=leader;edge=X"),
    _ev("e1", 15.0, "platoon_join", "9", 4, detail="role=follower;edge=X"),
    _ev("e1", 40.0, "edge_exit", "L1", 1), _ev("e1", 41.0, "edge_exit", "L1", 2),
    _ev("e1", 42.0, "edge_exit", "L2", 3), _ev("e1", 43.0, "edge_exit", "X", 4),
    _ev("e1", 44.0, "edge_exit", "L1", 5), _ev("e1", 45.0, "edge_exit", "L1", 6, "ordinary"),
    _ev("e1", 100.0, "arrive", "x", 1),  # the log's end: vehicle 3 never leaves (80 s)
    # case k (keyword links): the join edge M stands for them
    *[_ev("k1", 0.0, "depart", "x", v) for v in (1, 2, 3)],
    _ev("k1", 5.0, "platoon_join", "1", 1, detail="role=leader;edge=M"),
    _ev("k1", 5.0, "platoon_join", "1", 2, detail="role=follower;edge=M"),
    _ev("k1", 8.0, "platoon_leave", "1", 2, detail="reason=edge"),
    # a join on a junction-internal edge: no platoon link, not counted
    _ev("k1", 9.0, "platoon_join", "1", 3, detail="role=follower;edge=:J1_0"),
    *[_ev("k1", 9.0 + v, "edge_exit", "M", v) for v in (1, 2, 3)],
]  # fmt: skip


@pytest.fixture
def rows(log):
    runs = log.runs_table([
        {"run_id": "e1", "case_id": "e", "simulator": "sumo", "kind": "cacc", "share": 0.5,
         "config_json": json.dumps({"platoon_links": ["L1", "L2"]})},
        {"run_id": "k1", "case_id": "k", "simulator": "sumo", "kind": "cacc", "share": 0.5,
         "config_json": json.dumps({"platoon_links": "base"})},
        {"run_id": "a1", "case_id": "a", "simulator": "sumo", "kind": "acc", "share": 0.5},
    ])  # fmt: skip
    con = log.connect(runs, EVENTS)
    return {r["case_id"]: r for r in log.query(con, "platoon_participation")}


def test_explicit_links(rows):
    e = rows["e"]
    assert (e["link_edges"], e["n_link_edges"], e["arm"]) == ("L1,L2", 2, "cacc_base")
    assert (e["n_cacc_on_links"], e["n_joined"], e["join_share"]) == (4, 3, 0.75)
    assert (e["n_platoons"], e["mean_platoon_size_veh"], e["max_platoon_size_veh"]) == (1, 3, 3)
    assert e["follower_time_s"] == 100.0  # 20 s (vehicle 2) + 80 s (vehicle 3, to the end)
    assert e["follower_time_per_joined_s"] == pytest.approx(33.3)


def test_keyword_links_are_the_join_edges(rows):
    k = rows["k"]
    assert (k["link_edges"], k["n_cacc_on_links"], k["n_joined"]) == ("M", 3, 2)
    assert k["join_share"] == pytest.approx(0.667)
    assert (k["n_platoons"], k["mean_platoon_size_veh"], k["follower_time_s"]) == (1, 2, 3.0)
    assert set(rows) == {"e", "k"}  # a case without CACC vehicles has no row
