"""The SUMO metric queries on hand-made event logs (exact values) and on a real short run."""

from __future__ import annotations

import json

import duckdb
import pyarrow as pa
import pytest

from eventlog.schema import SIM_RUNS_SCHEMA, events_schema, steps_schema
from pipeline.sql.catalog import connect_tables
from pipeline.sql.loader import load_queries


def sql(name: str) -> str:
    return load_queries().get(name).text  # any layer of queries/


def runs_table(rows: list[dict]) -> pa.Table:
    full = []
    for r in rows:
        base = {f.name: None for f in SIM_RUNS_SCHEMA}
        base.update(simulator="sumo", scenario="arterial", model="IDM", experiment="arterial")
        base.update(r)
        base["config_json"] = json.dumps({"platoon_links": r.pop("links", "base")})
        full.append(base)
    return pa.Table.from_pylist(full, schema=SIM_RUNS_SCHEMA)


def events_table(rows: list[dict]) -> pa.Table:
    schema = events_schema()
    full = [{f.name: r.get(f.name) for f in schema} for r in rows]
    return pa.Table.from_pylist(full, schema=schema)


def trip(run: str, veh: int, cls: str, route: str, sched: float, dep: float, arr: float) -> list:
    return [
        {
            "run_id": run,
            "t": dep,
            "kind": "depart",
            "veh_id": veh,
            "vtype": cls,
            "detail": f"route={route};class={cls};scheduled_s={sched:.2f}",
        },
        {
            "run_id": run,
            "t": arr,
            "kind": "arrive",
            "veh_id": veh,
            "vtype": cls,
            "detail": f"route={route};class={cls}",
        },
    ]


def con_with(**tables: pa.Table) -> duckdb.DuckDBPyConnection:
    con = connect_tables(**tables)
    return con


@pytest.fixture
def travel_con() -> duckdb.DuckDBPyConnection:
    runs = runs_table(
        [
            {"run_id": "r0", "kind": "acc", "share": 0.0, "seed": 1, "links": "base"},
            {"run_id": "ra", "kind": "acc", "share": 0.5, "seed": 1, "links": "base"},
            {"run_id": "rc", "kind": "cacc", "share": 0.5, "seed": 1, "links": "base"},
            {"run_id": "rx", "kind": "cacc", "share": 0.5, "seed": 1, "links": "extra"},
        ]
    )
    ev = []
    ev += trip("r0", 1, "ordinary", "A", 0.0, 10.0, 110.0)  # 100 s, 10 s delay
    ev += trip("r0", 2, "ordinary", "B", 5.0, 5.0, 205.0)  # 200 s
    ev += trip("ra", 1, "acc", "A", 0.0, 0.0, 80.0)
    ev += trip("ra", 2, "ordinary", "A", 5.0, 9.0, 99.0)  # 90 s, 4 s delay
    ev += trip("rc", 1, "cacc", "A", 0.0, 0.0, 70.0)
    ev += trip("rc", 2, "ordinary", "A", 5.0, 5.0, 95.0)
    ev += trip("rx", 1, "cacc", "A", 0.0, 0.0, 60.0)
    ev += trip("rx", 2, "ordinary", "A", 5.0, 5.0, 85.0)
    ev += trip("rc", 3, "cacc", "J2_ns", 0.0, 0.0, 50.0)  # not on route A/B: ignored
    ev.append(
        {
            "run_id": "rc",
            "t": 3.0,
            "kind": "depart",
            "veh_id": 4,
            "vtype": "cacc",
            "detail": "route=B;class=cacc;scheduled_s=1.00",
        }
    )  # never arrives: left out
    return con_with(runs=runs, events=events_table(ev))


def test_travel_times_table6_layout(travel_con: duckdb.DuckDBPyConnection) -> None:
    rows = travel_con.execute(sql("travel_times")).fetchall()
    cols = [d[0] for d in travel_con.description]
    got = {
        (r[cols.index("share_pct")], r[cols.index("class")]): dict(zip(cols, r, strict=True))
        for r in rows
    }
    assert list(got) == [
        (0, "ordinary"),
        (0, "all"),
        (50, "ordinary"),
        (50, "equipped"),
        (50, "all"),
    ]
    zero = got[(0, "ordinary")]
    # share 0 fills both kinds
    assert (zero["a_acc_s"], zero["a_cacc_s"], zero["b_acc_s"], zero["b_cacc_s"]) == (
        100.0,
        100.0,
        200.0,
        200.0,
    )
    assert (zero["a_acc_delay_s"], zero["b_acc_delay_s"]) == (10.0, 0.0)
    assert (zero["vehicles_per_run_a"], zero["n_runs_acc"], zero["n_runs_cacc"]) == (1.0, 1, 1)
    half = got[(50, "ordinary")]
    assert (half["a_acc_s"], half["a_cacc_s"], half["a_acc_delay_s"]) == (90.0, 90.0, 4.0)
    assert half["b_cacc_s"] is None
    assert got[(50, "equipped")]["a_cacc_s"] == 70.0  # base links only (default)
    assert got[(50, "all")]["a_acc_s"] == 85.0
    assert got[(50, "all")]["n_runs_cacc"] == 1


def test_travel_times_platoon_links_variable(travel_con: duckdb.DuckDBPyConnection) -> None:
    travel_con.execute("set variable platoon_links = 'extra'")
    rows = travel_con.execute(
        f"select share_pct, class, a_cacc_s from ({sql('travel_times')}) where share_pct = 50"
    ).fetchall()
    assert rows == [(50, "ordinary", 80.0), (50, "equipped", 60.0), (50, "all", 70.0)]


def test_platoon_links_table7_layout(travel_con: duckdb.DuckDBPyConnection) -> None:
    rows = travel_con.execute(
        f"select share_pct, class, a_base_s, a_extra_s, b_base_s, n_runs_base, n_runs_extra "
        f"from ({sql('platoon_links')})"
    ).fetchall()
    assert rows == [
        (50, "ordinary", 90.0, 80.0, None, 1, 1),
        (50, "cacc", 70.0, 60.0, None, 1, 1),
        (50, "all", 80.0, 70.0, None, 1, 1),
    ]


def steps_table(rows: list[dict]) -> pa.Table:
    schema = steps_schema()
    full = []
    for r in rows:
        row = {f.name: None for f in schema}
        row.update(run_id="q", vtype="ordinary")
        row.update(r)
        full.append(row)
    plain = pa.schema(
        [
            pa.field(f.name, pa.string() if pa.types.is_dictionary(f.type) else f.type)
            for f in schema
        ]
    )
    return pa.Table.from_pylist(full, schema=plain)


QUEUE_SIGNALS = ((0.0, 0, "Gr"), (5.0, 1, "rG"), (10.0, 0, "Gr"), (15.0, 1, "rG"))
QUEUE_SIGNALS += ((20.0, 0, "Gr"), (25.0, 1, "rG"))
# halting vehicles on m1 at t (s); absent = 0
QUEUE_HALTING = {0: 2, 1: 1, 2: 1, 3: 1, 4: 1, 10: 3, 11: 1, 12: 1, 13: 1, 14: 1, 15: 1}
QUEUE_HALTING |= {20: 5, 21: 1, 22: 1, 23: 1, 24: 1, 25: 2, 26: 4, 27: 4, 28: 4, 29: 4}
QUEUE_EXPECTED_M1 = [
    ("m1", 1, 0.0, 5.0, 10.0, 2, 0, 0, True, 0, 10),
    # the halting count touches 0 (t = 16..19) but 1 vehicle still stands at green end
    ("m1", 2, 10.0, 15.0, 20.0, 3, 0, 1, False, 1, 10),
    ("m1", 3, 20.0, 25.0, 29.0, 5, 1, 2, False, 2, 10),
]
QUEUE_COLUMNS = (
    "approach, cycle, cycle_start_s, green_end_s, cycle_end_s, max_halting_veh, "
    "min_halting_veh, residual_veh, clears, uncleared_streak, n_samples"
)


def queue_signal_events() -> list[dict]:
    """Link 0 belongs to m1, link 1 to c2; m1 green 0-5, 10-15, 20-25; c2 green in between."""
    return [
        {
            "run_id": "q",
            "t": t,
            "kind": "signal",
            "source": "J2",
            "detail": f"phase={p};state={state};in=c2,m1;links=m1,c2",
        }
        for t, p, state in QUEUE_SIGNALS
    ]


def test_queue_lengths_from_queue_events_per_lane() -> None:
    ev = queue_signal_events()
    for t in range(30):  # m1 has two lanes: the halting vehicles split 1 : rest
        n = QUEUE_HALTING.get(t, 0)
        for lane, h in (("m1_0", min(n, 1)), ("m1_1", n - min(n, 1)), ("c2_0", 0)):
            edge = lane.rsplit("_", 1)[0]
            detail = f"edge={edge};halting={h}"
            ev.append(
                {"run_id": "q", "t": float(t), "kind": "queue", "source": lane, "detail": detail}
            )
    # a steps log with other numbers: ignored for a run that has queue events
    steps = [{"t": float(t), "veh_id": t, "edge": "m1", "v": 0.0} for t in range(30)]
    con = con_with(events=events_table(ev), steps=steps_table(steps))
    rows = con.execute(f"select {QUEUE_COLUMNS} from ({sql('queue_lengths')})").fetchall()
    assert [r for r in rows if r[0] == "m1"] == QUEUE_EXPECTED_M1
    c2 = [r for r in rows if r[0] == "c2"]
    assert [(r[2], r[5], r[8]) for r in c2] == [(5.0, 0, True), (15.0, 0, True), (25.0, 0, True)]


def test_queue_lengths_cycles_and_streaks() -> None:
    """A run without queue events: the halting counts come from the steps log."""
    # link 0 belongs to m1, link 1 to c2; m1 green 0-5, 10-15, 20-25; c2 green in between
    sig = [
        {
            "run_id": "q",
            "t": t,
            "kind": "signal",
            "source": "J2",
            "detail": f"phase={p};state={state};in=c2,m1;links=m1,c2",
        }
        for t, p, state in (
            (0.0, 0, "Gr"),
            (5.0, 1, "rG"),
            (10.0, 0, "Gr"),
            (15.0, 1, "rG"),
            (20.0, 0, "Gr"),
            (25.0, 1, "rG"),
        )
    ]
    halting = {
        0: 2,
        1: 1,
        2: 1,
        3: 1,
        4: 1,
        10: 3,
        11: 1,
        12: 1,
        13: 1,
        14: 1,
        15: 1,
        20: 5,
        21: 1,
        22: 1,
        23: 1,
        24: 1,
        25: 2,
        26: 4,
        27: 4,
        28: 4,
        29: 4,
    }
    steps = []
    for t in range(30):
        n = halting.get(t, 0)
        steps += [{"t": float(t), "veh_id": 100 * t + i, "edge": "m1", "v": 0.0} for i in range(n)]
        steps.append({"t": float(t), "veh_id": 10_000 + t, "edge": "m1", "v": 5.0})
    con = con_with(events=events_table(sig), steps=steps_table(steps))
    rows = con.execute(
        f"select approach, cycle, cycle_start_s, green_end_s, cycle_end_s, max_halting_veh, "
        f"min_halting_veh, residual_veh, clears, uncleared_streak, n_samples "
        f"from ({sql('queue_lengths')})"
    ).fetchall()
    m1 = [r for r in rows if r[0] == "m1"]
    assert m1 == [
        ("m1", 1, 0.0, 5.0, 10.0, 2, 0, 0, True, 0, 10),
        # the halting count touches 0 (t = 16..19) but 1 vehicle still stands at green end
        ("m1", 2, 10.0, 15.0, 20.0, 3, 0, 1, False, 1, 10),
        ("m1", 3, 20.0, 25.0, 29.0, 5, 1, 2, False, 2, 10),
    ]
    # the cross street saw no vehicle: zero halting, every cycle clears
    c2 = [r for r in rows if r[0] == "c2"]
    assert [(r[2], r[5], r[8]) for r in c2] == [(5.0, 0, True), (15.0, 0, True), (25.0, 0, True)]


def test_platoons_sizes_and_lifetimes() -> None:
    runs = runs_table([{"run_id": "q", "kind": "cacc", "share": 0.5, "seed": 1}])
    rows = []
    for t in range(5):  # platoon 1: 3 members on m1 for t = 0..4
        for i, role in enumerate(("leader", "follower", "follower")):
            rows.append(
                {
                    "t": float(t),
                    "veh_id": i,
                    "vtype": "cacc",
                    "edge": "m1",
                    "platoon_id": 1,
                    "platoon_role": role,
                }
            )
    for t in range(2):  # platoon 2: 2 members on m2 for t = 0..1
        for i, role in enumerate(("leader", "follower")):
            rows.append(
                {
                    "t": float(t),
                    "veh_id": 10 + i,
                    "vtype": "cacc",
                    "edge": "m2",
                    "platoon_id": 2,
                    "platoon_role": role,
                }
            )
    rows.append(
        {"t": 0.0, "veh_id": 20, "vtype": "cacc", "edge": "m2", "platoon_role": "standalone"}
    )
    rows.append(
        {
            "t": 5.0,
            "veh_id": 1,
            "vtype": "cacc",
            "edge": "a3",
            "platoon_id": 1,
            "platoon_role": "follower",
        }
    )  # logged one period after leaving: not counted
    joins = events_table(
        [
            {
                "run_id": "q",
                "t": 0.0,
                "kind": "platoon_join",
                "source": str(p),
                "veh_id": v,
                "detail": f"role=follower;edge={e}",
            }
            for p, v, e in ((1, 1, "m1"), (2, 11, "m2"))
        ]
    )
    con = con_with(runs=runs, steps=steps_table(rows), events=joins)
    got = con.execute(
        f"select edge, n_platoons, n_followers, mean_size_veh, max_size_veh, mean_lifetime_s, "
        f"follower_share, share_pct, links from ({sql('platoons')})"
    ).fetchall()
    assert got == [
        ("m1", 1, 2, 3.0, 3, 5.0, round(2 / 3, 3), 50, "base"),
        ("m2", 1, 1, 2.0, 2, 1.0, 0.4, 50, "base"),
    ]


def test_queue_events_agree_with_the_steps_log(cacc_run, connect) -> None:
    """SUMO's lane halting numbers (queue events) and the vehicles' own speeds (steps log,
    every 1 s at the same steps) give the same queue table, but for the last cycle of each
    approach: the steps log has no sample once the network is empty, the queue events do."""
    last = (
        "select * from ({}) qualify cycle < max(cycle) over (partition by run_id, tls, approach) "
        "order by run_id, tls, approach, cycle"
    )
    con = connect(cacc_run)
    from_queue = con.execute(last.format(sql("queue_lengths"))).fetchall()
    no_queue = cacc_run.events.filter(pa.compute.not_equal(cacc_run.events["kind"], "queue"))
    con2 = con_with(runs=cacc_run.runs, steps=cacc_run.steps, events=no_queue)
    from_steps = con2.execute(last.format(sql("queue_lengths"))).fetchall()
    assert len(from_queue) > 50
    assert max(r[7] for r in from_queue) >= 5  # max_halting_veh: real queues
    assert from_queue == from_steps


def test_queries_on_a_real_run(cacc_run, connect) -> None:
    con = connect(cacc_run)
    q = con.execute(
        f"select max(max_halting_veh), count(*) from ({sql('queue_lengths')}) where approach = 'm1'"
    ).fetchone()
    assert 5 <= q[0] <= 40
    assert q[1] >= 5  # one row per J2 cycle
    tt = con.execute(f"select * from ({sql('travel_times')})").fetchall()
    assert [r[4] for r in tt] == ["ordinary", "equipped", "all"]
    # travel times on the ~2 km routes: more than free flow (~150 s), less than 20 minutes
    assert all(150.0 < r[6] < 1200.0 for r in tt)  # a_cacc_s
    p = con.execute(f"select edge, n_platoons from ({sql('platoons')})").fetchall()
    assert {e for e, _ in p} <= {"m1", "m2", "a3", "b3"}
    assert sum(n for _, n in p) > 5


def ev(run: str, t: float, kind: str, veh: int | None = None, **kw: object) -> dict:
    return {"run_id": run, "t": t, "kind": kind, "veh_id": veh, "vtype": "ordinary", **kw}


@pytest.fixture
def teleport_con() -> duckdb.DuckDBPyConnection:
    runs = runs_table(
        [
            {"run_id": "t1", "kind": "cacc", "share": 0.5, "seed": 1},
            {"run_id": "t2", "kind": "acc", "share": 0.0, "seed": 2},  # recorded before the log
            {"run_id": "t3", "kind": "acc", "share": 0.0, "seed": 3},  # no vehicle teleported
        ]
    )
    rows = [ev("t1", float(i), "depart", i) for i in range(8)]
    rows += [ev("t2", float(i), "depart", i) for i in range(2)]
    rows += [ev("t3", 0.0, "depart", 0), ev("t3", 500.0, "sumo_statistics", source="s")]
    jam = "reason=jam;lane=m1_0;edge=m1;end_t=412.5;end_lane=m2_1;end_edge=m2"
    rows += [
        ev("t1", 100.0, "teleport", 3, source="m1_0", detail=jam),
        ev("t1", 50.0, "teleport", 5, source="cJ2n_in_0", detail="reason=yield;lane=cJ2n_in_0"),
        ev("t1", 70.0, "teleport", 6, source="m2_1", detail="reason=wrong lane;lane=m2_1;edge=m2"),
        ev("t1", 70.0, "teleport", 7, source="m2_0", detail="reason=collision;lane=m2_0;edge=m2"),
        ev("t1", 71.0, "collision", 7, source="m2_0", detail="victim=6;type=collision"),
        ev("t1", 30.0, "emergency_braking", 2, source="m1_0", detail="decel=9;wished=2"),
        ev("t1", 31.0, "emergency_braking", 2, source="m1_0", detail="decel=9;wished=2"),
        ev("t1", 32.0, "emergency_stop", 4, source="m1_1", detail="because=x;decel=3"),
        ev("t1", 900.0, "sumo_statistics", source="statistic-output", detail="teleports=4"),
        ev("t2", 20.0, "teleport", 1, detail="start"),  # the old detail
    ]
    return con_with(runs=runs, events=events_table(rows))


def test_teleports_one_row_per_teleport(teleport_con: duckdb.DuckDBPyConnection) -> None:
    rows = teleport_con.execute(sql("teleports")).fetchall()
    cols = [d[0] for d in teleport_con.description]
    assert cols == [
        "run_id", "t_s", "veh_id", "vtype", "edge", "lane", "reason",
        "end_t_s", "end_edge", "end_lane", "duration_s",
    ]  # fmt: skip
    assert rows == [
        ("t1", 50.0, 5, "ordinary", None, "cJ2n_in_0", "yield", None, None, None, None),
        ("t1", 70.0, 6, "ordinary", "m2", "m2_1", "wrong lane", None, None, None, None),
        ("t1", 70.0, 7, "ordinary", "m2", "m2_0", "collision", None, None, None, None),
        ("t1", 100.0, 3, "ordinary", "m1", "m1_0", "jam", 412.5, "m2", "m2_1", 312.5),
        ("t2", 20.0, 1, "ordinary", None, None, "unknown", None, None, None, None),
    ]


def test_teleport_summary_per_1000_vehicles(teleport_con: duckdb.DuckDBPyConnection) -> None:
    rows = teleport_con.execute(sql("teleport_summary")).fetchall()
    cols = [d[0] for d in teleport_con.description]
    got = {r[0]: dict(zip(cols, r, strict=True)) for r in rows}
    t1 = got["t1"]
    # 4 teleports among 8 departed vehicles: 500 per 1000, 125 for each of the 4 reasons
    assert (t1["n_departed"], t1["n_teleports"], t1["teleports_per_1000_veh"]) == (8, 4, 500.0)
    assert (t1["jam_per_1000_veh"], t1["yield_per_1000_veh"]) == (125.0, 125.0)
    assert (t1["wrong_lane_per_1000_veh"], t1["other_per_1000_veh"]) == (125.0, 125.0)
    assert (t1["collisions"], t1["emergency_braking"], t1["emergency_stops"]) == (1, 2, 1)
    t2 = got["t2"]  # no SUMO log read for that run: emergency counts unknown, not 0
    assert (t2["n_teleports"], t2["teleports_per_1000_veh"], t2["other_per_1000_veh"]) == (
        1,
        500.0,
        500.0,
    )
    assert (t2["emergency_braking"], t2["emergency_stops"], t2["collisions"]) == (None, None, 0)
    t3 = got["t3"]
    assert (t3["n_teleports"], t3["teleports_per_1000_veh"], t3["emergency_braking"]) == (0, 0.0, 0)
