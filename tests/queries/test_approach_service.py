"""queries/intermediate/approach_cycles.sql and queries/final/approach_service.sql on a
hand-made log: one signal J1 whose links 1-2 come from edge a and link 3 from edge b, two
seeds of one case. Expected values are counted by hand from the events below."""

import pytest

SIGNALS = [  # (t, state): a open 0-34 and 64-98, b open 34-64 and from 98 (never closes)
    (0.0, "GGr"), (30.0, "yyr"), (34.0, "rrG"), (60.0, "rry"), (64.0, "GGr"), (94.0, "yyr"),
    (98.0, "rrG"),
]  # fmt: skip


def _ev(run, t, kind, source, veh=None, detail=None):
    return {"run_id": run, "t": t, "kind": kind, "source": source, "veh_id": veh,
            "vtype": "ordinary" if veh is not None else None, "v": None, "gap": None,
            "detail": detail}  # fmt: skip


def _signals(run):
    return [_ev(run, t, "signal", "J1", detail=f"phase=0;state={s};in=x;links=a,a,b")
            for t, s in SIGNALS]  # fmt: skip


def _exits(run, edge, times):
    return [_ev(run, t, "edge_exit", edge, veh=i) for i, t in enumerate(times)]


EVENTS = [
    *_signals("r1"),
    # a: 5, 10, 15 and 33 (yellow) in green 1; 40 on red; 70, 80, 97.9 in green 2; 98 closed
    *_exits("r1", "a", [5.0, 10.0, 15.0, 33.0, 40.0, 70.0, 80.0, 97.9, 98.0]),
    # b: 35, 50, 63.9 (yellow) in its green 1; 64 closed; b's green from 98 never closes
    *_exits("r1", "b", [35.0, 50.0, 63.9, 64.0, 99.0]),
    # queue samples of run 1: 2 halting on a at the end of green 1, none at the end of green 2
    _ev("r1", 29.0, "queue", "a_0", detail="edge=a;halting=2"),
    _ev("r1", 59.0, "queue", "b_0", detail="edge=b;halting=0"),
    _ev("r1", 93.0, "queue", "a_0", detail="edge=a;halting=0"),
    *_signals("r2"),
    *_exits("r2", "a", [1.0, 2.0]),  # 2 in green 1, none in green 2; run 2 has no queue log
]


@pytest.fixture
def con(log):
    runs = log.runs_table([
        {"run_id": r, "case_id": "c", "seed": seed, "simulator": "sumo", "scenario": "arterial",
         "kind": "acc", "share": 0.5} for r, seed in (("r1", 1), ("r2", 2))
    ])  # fmt: skip
    return log.connect(runs, EVENTS)


def test_each_green_counts_the_exits_of_its_green_and_yellow(log, con):
    got = {(r["run_id"], r["approach"], r["cycle"]): (r["green_start_s"], r["open_end_s"],
           r["served_veh"], r["clears"]) for r in log.query(con, "approach_cycles")}  # fmt: skip
    assert got == {
        ("r1", "a", 1): (0.0, 34.0, 4, False),
        ("r1", "a", 2): (64.0, 98.0, 3, True),
        ("r1", "b", 1): (34.0, 64.0, 3, True),
        ("r2", "a", 1): (0.0, 34.0, 2, None),
        ("r2", "a", 2): (64.0, 98.0, 0, None),
        ("r2", "b", 1): (34.0, 64.0, 0, None),
    }


def test_service_pools_the_greens_of_the_case_seeds(log, con):
    rows = {r["approach"]: r for r in log.query(con, "approach_service")}
    a = rows["a"]
    assert (a["arm"], a["share_pct"], a["n_runs"], a["n_greens"]) == ("acc", 50, 2, 4)
    assert a["served_per_green_veh"] == 2.25  # (4 + 3 + 2 + 0) / 4
    assert a["sd_served_per_green_veh"] == pytest.approx(1.71)  # sqrt(8.75 / 3)
    assert a["served_per_open_hour_veh"] == 238  # 3600 x 9 / 136
    assert (a["clear_share"], a["n_greens_with_queue"]) == (0.5, 2)
    b = rows["b"]
    assert (b["n_greens"], b["served_per_green_veh"], b["clear_share"]) == (2, 1.5, 1.0)


def test_a_permanent_green_arrow_does_not_stop_its_approach_cycling(log):
    """Edge a also has a right turn on a green arrow (link 1, 'g' in every state): a's
    greens are those of its other link, exactly as without the arrow; in queue_lengths.sql
    too (its cycles start at the same greens, so both tables still pair up)."""
    states = [(0.0, "gGr"), (30.0, "gyr"), (34.0, "grG"), (60.0, "gry"), (64.0, "gGr")]
    events = [
        *[_ev("r1", t, "signal", "J1", detail=f"phase=0;state={s};in=x;links=a,a,b")
          for t, s in states],
        *_exits("r1", "a", [5.0, 33.0, 40.0, 50.0]),  # 2 in a's green + yellow, 2 on red
        _ev("r1", 29.0, "queue", "a_0", detail="edge=a;halting=1"),
    ]  # fmt: skip
    runs = log.runs_table([{"run_id": "r1", "case_id": "c", "seed": 1, "simulator": "sumo",
                            "scenario": "arterial", "kind": "acc", "share": 0.5}])  # fmt: skip
    con = log.connect(runs, events)
    got = {(r["approach"], r["cycle"]): (r["green_start_s"], r["open_end_s"], r["served_veh"])
           for r in log.query(con, "approach_cycles")}  # fmt: skip
    assert got == {("a", 1): (0.0, 34.0, 2), ("b", 1): (34.0, 64.0, 0)}
    queues = {(r["approach"], r["cycle"]): (r["cycle_start_s"], r["green_end_s"], r["clears"])
              for r in log.query(con, "queue_lengths")}  # fmt: skip
    assert queues[("a", 1)] == (0.0, 30.0, False)
