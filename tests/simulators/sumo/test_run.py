"""Short arterial runs (3 minutes of demand): the properties the issue asks to show."""

from __future__ import annotations

import itertools
from pathlib import Path

import pyarrow as pa
import pytest

from eventlog.schema import SIM_RUNS_SCHEMA
from eventlog.schema import SimulationResult as Result
from simulators.sumo import SumoConfig, build_scenario, simulate, vehicle_classes

ENABLED = ("m1", "m2")


@pytest.mark.slow
def test_runs_row(cacc_run: Result, cacc_config: SumoConfig) -> None:
    assert cacc_run.runs.schema == SIM_RUNS_SCHEMA
    row = cacc_run.runs.to_pylist()[0]
    assert row["run_id"] == f"sumo-{cacc_config.identity_digest()}-r000"
    assert row["simulator"] == "sumo"
    assert row["scenario"] == "arterial"
    assert row["experiment"] == "arterial"
    assert row["model"] == "IDM"
    assert (row["kind"], row["share"], row["seed"]) == ("cacc", 0.5, 3)
    assert row["config_json"] == cacc_config.canonical_json()
    assert row["dt_s"] == 0.1
    # simulated until the network is empty: after the 180 s of demand, before max_time_s
    last_arrival = max(r["t"] for r in cacc_run.events.to_pylist() if r["kind"] == "arrive")
    assert row["duration_s"] == pytest.approx(last_arrival)
    assert 180.0 < row["duration_s"] < 1200.0


def test_every_vehicle_departs_and_arrives_without_collision(cacc_run: Result, connect) -> None:
    con = connect(cacc_run)
    counts = dict(con.execute("select kind, count(*) from events group by kind").fetchall())
    assert "collision" not in counts
    assert "teleport" not in counts
    n_trips = len(build_scenario(SumoConfig(seed=3, duration_s=180.0)).trips)
    assert counts["depart"] == counts["arrive"] == n_trips
    missing = con.execute(
        "select count(*) from events d where kind = 'depart' and not exists "
        "(select 1 from events a where a.kind = 'arrive' and a.veh_id = d.veh_id)"
    ).fetchone()
    assert missing == (0,)


def test_classes_follow_the_seeded_draw(cacc_run: Result, cacc_config: SumoConfig) -> None:
    trips = build_scenario(cacc_config).trips
    expected = vehicle_classes(trips, 3, 0.5, "cacc")
    departs = (
        cacc_run.events.filter(pa.compute.equal(cacc_run.events["kind"], "depart"))
        .select(["veh_id", "vtype", "detail"])
        .to_pylist()
    )
    # veh_id is the int32 index in the trip list; SUMO's own id is kept in the detail
    assert cacc_run.events.schema.field("veh_id").type == pa.int32()
    assert cacc_run.steps.schema.field("veh_id").type == pa.int32()
    assert cacc_run.steps.schema.field("leader_id").type == pa.int32()
    got = {trips[r["veh_id"]].veh_id: r["vtype"] for r in departs}
    assert got == expected
    for r in departs:
        tr = trips[r["veh_id"]]
        assert r["detail"] == (
            f"route={tr.route};class={r['vtype']};scheduled_s={tr.depart_s:.2f};sumo_id={tr.veh_id}"
            f";vtype_id={r['vtype']};vclass=passenger;route_id=;from={tr.edges[0]}"
            f";to={tr.edges[-1]};length_m=5"
        )  # the arterial: acclab's vTypes (5 m cars), inline routes


def test_platoons_form_only_on_enabled_edges(cacc_run: Result, connect) -> None:
    con = connect(cacc_run)
    joins = con.execute(
        "select regexp_extract(detail, 'edge=([^;]*)', 1) as edge, count(*) from events "
        "where kind = 'platoon_join' group by 1"
    ).fetchall()
    assert sum(n for _, n in joins) > 20
    # leaders may be inside J2, between the two enabled edges
    assert {e for e, _ in joins if not e.startswith(":J2_")} <= set(ENABLED)
    # A member may be logged at most one manager period (1 s = one record) after leaving.
    late = con.execute(
        """
        with s as (
            select veh_id, t, cast(edge as varchar) as edge, platoon_id,
                lag(cast(edge as varchar)) over (partition by veh_id order by t) as prev_edge
            from steps
        )
        select count(*) from s
        where platoon_id is not null and edge not in ('m1', 'm2') and edge not like ':%'
          and (prev_edge is null or (prev_edge not in ('m1', 'm2') and prev_edge not like ':%'))
        """
    ).fetchone()
    assert late == (0,)
    roles = dict(
        con.execute(
            "select cast(platoon_role as varchar), count(*) from steps where vtype = 'cacc' "
            "group by 1"
        ).fetchall()
    )
    assert roles["follower"] > 0 and roles["leader"] > 0 and roles["standalone"] > 0
    assert con.execute(
        "select count(*) from steps where vtype <> 'cacc' and platoon_role is not null"
    ).fetchone() == (0,)


def test_follower_parameters_are_restored(cacc_run: Result, connect) -> None:
    con = connect(cacc_run)
    # cf_mode is the SUMO vType driving the vehicle at that step.
    mismatch = con.execute(
        """
        select count(*) from steps
        where vtype = 'cacc'
          and ((platoon_role = 'follower') <> (cf_mode = 'cacc_follower'))
        """
    ).fetchone()
    assert mismatch == (0,)
    restored = con.execute(
        """
        with s as (
            select veh_id, t, cast(platoon_role as varchar) as role, cast(cf_mode as varchar) as cf,
                lag(cast(platoon_role as varchar)) over (partition by veh_id order by t) as prev
            from steps where vtype = 'cacc'
        )
        select count(*), count(*) filter (where cf = 'cacc') from s
        where prev = 'follower' and role <> 'follower'
        """
    ).fetchone()
    assert restored[0] > 0
    assert restored[0] == restored[1]
    leaves = con.execute("select count(*) from events where kind = 'platoon_leave'").fetchone()
    assert leaves[0] > 0
    # A follower is always in a platoon, and the follower vType is never used away from the
    # enabled edges (beyond one manager period = one recorded step after leaving them).
    orphans = con.execute(
        "select count(*) from steps where platoon_role = 'follower' and platoon_id is null"
    ).fetchone()
    assert orphans == (0,)
    away = con.execute(
        """
        with s as (
            select cast(edge as varchar) as edge, cast(cf_mode as varchar) as cf,
                lag(cast(edge as varchar)) over (partition by veh_id order by t) as prev_edge
            from steps
        )
        select count(*) from s
        where cf = 'cacc_follower' and edge not in ('m1', 'm2') and edge not like ':%'
          and (prev_edge is null or (prev_edge not in ('m1', 'm2') and prev_edge not like ':%'))
        """
    ).fetchone()
    assert away == (0,)


def test_followers_drive_closer_than_standalone(cacc_run: Result, connect) -> None:
    con = connect(cacc_run)
    # 10th percentile of the time headway (gap - minGap) / v at speed: close to the vType's
    # tau (0.8 s for followers, 1.1 s for standalone CACC with the ACC parameters).
    rows = dict(
        con.execute(
            """
            select cast(platoon_role as varchar), quantile_cont((gap - 3) / v, 0.1)
            from steps where vtype = 'cacc' and v > 10 and gap is not null
              and cast(edge as varchar) in ('m1', 'm2')
            group by 1
            """
        ).fetchall()
    )
    assert 0.8 <= rows["follower"] <= 1.05
    assert 1.1 <= rows["standalone"] <= 1.4
    assert rows["follower"] < 0.85 * rows["standalone"]


def test_acc_run_has_no_platoons(acc_run: Result, connect) -> None:
    con = connect(acc_run)
    assert con.execute("select count(*) from events where kind like 'platoon%'").fetchone() == (0,)
    assert con.execute("select count(*) from steps where platoon_id is not null").fetchone() == (0,)
    types = {
        r[0] for r in con.execute("select distinct cast(cf_mode as varchar) from steps").fetchall()
    }
    assert types == {"ordinary", "acc"}


def test_signals_and_detectors(cacc_run: Result, connect) -> None:
    con = connect(cacc_run)
    starts = [
        t
        for (t,) in con.execute(
            "select t from events where kind = 'signal' and source = 'J2' "
            "and detail like 'phase=0;%' order by t"
        ).fetchall()
    ]
    assert len(starts) >= 5
    assert all(abs(b - a - 90.0) < 0.15 for a, b in itertools.pairwise(starts))
    first = con.execute(
        "select detail from events where kind = 'signal' and source = 'J2' order by t limit 1"
    ).fetchone()[0]
    assert first == "phase=0;state=GGrr;in=cJ2n_in,cJ2s_in,m1;links=m1,m1,cJ2n_in,cJ2s_in"
    lanes = {
        r[0]
        for r in con.execute(
            "select regexp_extract(detail, 'lane=([^;]*)', 1) from events where kind = 'detector'"
        ).fetchall()
    }
    assert {"m1_0", "m1_1", "cJ2n_in_0", "cJ2s_in_0", "a3_0", "b4_1"} <= lanes
    # every main-road vehicle crosses the J2 stop bar exactly once
    n = con.execute(
        """
        select count(*), count(distinct veh_id) from events
        where kind = 'detector' and detail like 'tls=J2;edge=m1;%'
        """
    ).fetchone()
    n_main = con.execute(
        "select count(*) from events where kind = 'depart' and detail like '%;sumo_id=main.%'"
    ).fetchone()[0]
    assert n[0] == n[1] == n_main


def test_same_seed_same_tables(cacc_run: Result, cacc_config: SumoConfig) -> None:
    again = simulate(cacc_config)
    assert again.runs.equals(cacc_run.runs)
    assert again.events.equals(cacc_run.events)
    assert again.steps.equals(cacc_run.steps)


def test_no_recording_gives_no_steps(cache_dir, short) -> None:
    r = simulate(short(cache_dir, duration_s=60.0, record_every_s=0.0))
    assert r.steps.num_rows == 0
    assert r.events.filter(pa.compute.equal(r.events["kind"], "arrive")).num_rows > 0


def test_simulate_prints_nothing_and_leaves_no_files(tmp_path: Path) -> None:
    """A fresh process (libsumo prints a banner at import, netconvert and SUMO log): silent."""
    import os
    import subprocess
    import sys

    cache, tmp = tmp_path / "cache", tmp_path / "tmp"
    tmp.mkdir()
    code = (
        "from simulators.sumo import SumoConfig, simulate\n"
        f"simulate(SumoConfig(duration_s=30.0, max_time_s=300.0, cache_dir={str(cache)!r},"
        " share=0.5, kind='cacc'))\n"
    )
    env = {**os.environ, "TMPDIR": str(tmp)}
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
        env=env,
    )
    assert (proc.stdout, proc.stderr) == ("", "")
    # only the network cache is written; the temporary directories are gone
    assert [p.name.split("-")[0] for p in cache.iterdir()] == ["arterial"]
    assert list(tmp.iterdir()) == []


def test_getters_and_subscriptions_readers_agree(cache_dir, short, monkeypatch) -> None:
    from simulators.sumo import loop as sumo_loop

    config = short(cache_dir, duration_s=60.0, share=0.5, kind="cacc")
    assert sumo_loop.READER == "getters"
    a = simulate(config)
    monkeypatch.setattr(sumo_loop, "READER", "subscriptions")
    b = simulate(config)
    assert a.steps.num_rows > 1000
    assert a.steps.equals(b.steps)
    assert a.events.equals(b.events)


def test_eidm_runs_without_gridlock(cache_dir, short, connect) -> None:
    r = simulate(short(cache_dir, duration_s=60.0, car_follow_model="EIDM", record_every_s=0.0))
    counts = dict(connect(r).execute("select kind, count(*) from events group by 1").fetchall())
    assert counts["depart"] == counts["arrive"] > 50
    assert "teleport" not in counts
    assert r.runs["model"].to_pylist() == ["EIDM"]


# Lines of SUMO 1.28 logs: the first four from a run of this machine's SUMO (the arterial at
# 2500 veh/h), the others in SUMO's wording of the same warnings (its docs and sources).
SUMO_LOG = """\
Warning: Teleporting vehicle 'J3_ns.0'; waited too long (yield), lane='cJ3n_in_0', time=49.00.
Warning: Vehicle 'J3_ns.0' ends teleporting on edge 'cJ3s_out', time=49.00.
Warning: Vehicle 'main.19' performs emergency braking on lane 'b3_0' with decel=9.00, \
wished=2.00, severity=1.00, time=230.00.
Loading net-file from 'x.net.xml' ... done (1ms).
Warning: Teleporting vehicle 'main.7'; waited too long (jam), lane='m1_1', time=1204.30.
Warning: Teleporting vehicle 'main.8'; waited too long (wrong lane), lane='m2_0', time=00:20:05.10.
Warning: Teleporting vehicle 'main.9'; collision with vehicle 'main.8', lane='m2_0', gap=-1.00, \
time=1300.00, stage=move.
Warning: Vehicle 'ramp.40' performs emergency stop at the end of lane 'r_0' because of a red \
traffic light (decel=-14.36, offset=0.75), time=717.50.
"""


def test_parse_message_log_on_sumo_lines() -> None:
    from simulators.sumo.outputs import LogEntry, parse_message_log

    assert parse_message_log(SUMO_LOG) == [
        LogEntry("teleport", "J3_ns.0", "cJ3n_in_0", 49.0, "yield"),
        LogEntry("teleport_end", "J3_ns.0", "cJ3s_out", 49.0),
        LogEntry(
            "emergency_braking", "main.19", "b3_0", 230.0, "",
            {"decel": 9.0, "wished": 2.0, "severity": 1.0},
        ),
        LogEntry("teleport", "main.7", "m1_1", 1204.3, "jam"),
        LogEntry("teleport", "main.8", "m2_0", 1205.1, "wrong lane"),
        LogEntry("teleport", "main.9", "m2_0", 1300.0, "collision"),
        LogEntry(
            "emergency_stop", "ramp.40", "r_0", 717.5, "because of a red traffic light",
            {"decel": -14.36, "offset": 0.75},
        ),
    ]  # fmt: skip


def test_teleports_carry_sumo_reason_lane_and_end(cache_dir, short, connect) -> None:
    """A saturated arterial with a 10 s teleport time: every teleport gets SUMO's reason and
    lane, the counts agree with SUMO's own statistics output, teleported platoon members
    drive with their own vType again and the platoon manager keeps its invariants."""
    from simulators.sumo import ArterialConfig

    art = ArterialConfig(main_demand_veh_h=2500.0, bottleneck_cross_demand_veh_h=900.0)
    r = simulate(
        short(
            cache_dir, duration_s=120.0, time_to_teleport_s=10.0, arterial=art,
            share=0.5, kind="cacc",
        )
    )  # fmt: skip
    con = connect(r)
    stats = con.execute("select detail from events where kind = 'sumo_statistics'").fetchall()
    assert len(stats) == 1
    sumo = dict(kv.split("=") for kv in stats[0][0].split(";"))
    tp = con.execute("select * from teleports").fetchall()
    assert len(tp) == int(sumo["teleports"]) > 20
    by_reason = dict(con.execute("select reason, count(*) from teleports group by 1").fetchall())
    for reason, key in (("jam", "jam"), ("yield", "yield"), ("wrong lane", "wrong_lane")):
        assert by_reason.get(reason, 0) == int(sumo[key])
    # every teleport has its lane and edge; every one reappeared, not before it left
    assert con.execute(
        "select count(*) from teleports where lane is null or edge is null or end_lane is null "
        "or not starts_with(lane, edge || '_') or end_t_s < t_s"
    ).fetchone() == (0,)
    n_em = con.execute(
        "select count(*) filter (where kind = 'emergency_braking'), "
        "count(*) filter (where kind = 'emergency_stop') from events"
    ).fetchone()
    assert n_em == (int(sumo["emergency_braking"]), int(sumo["emergency_stops"]))
    summary = con.execute(
        "select n_departed, n_teleports, teleports_per_1000_veh from teleport_summary"
    ).fetchone()
    assert summary[1] == len(tp) and summary[2] == round(1000 * len(tp) / summary[0], 3)
    # teleported platoon members left their platoon; cf_mode always agrees with the role
    assert (
        con.execute(
            "select count(*) from events "
            "where kind = 'platoon_leave' and detail = 'reason=teleport'"
        ).fetchone()[0]
        > 0
    )
    assert con.execute(
        "select count(*) from steps where vtype = 'cacc' "
        "and ((platoon_role = 'follower') <> (cf_mode = 'cacc_follower'))"
    ).fetchone() == (0,)
    # teleported CACC vehicles are managed again once back: every CACC step has a role
    assert con.execute(
        "select count(*) from steps where vtype = 'cacc' and platoon_role is null"
    ).fetchone() == (0,)


def test_sumo_acc_cacc_models(cache_dir, short, connect) -> None:
    """equipped_model sumo_acc_cacc: the equipped vTypes carry SUMO's ACC / CACC models
    (CACC falls back to ACC with tauCACCToACC), ordinary vehicles keep IDM, and a run works."""
    import xml.etree.ElementTree as ET

    from simulators.sumo.render import vtype_xml

    config = short(
        cache_dir, duration_s=60.0, share=0.5, kind="cacc", equipped_model="sumo_acc_cacc"
    )
    vtypes = {
        el.get("id"): el.attrib for el in ET.fromstring(f"<r>{vtype_xml(config)}</r>").iter("vType")
    }
    assert {k: v["carFollowModel"] for k, v in vtypes.items()} == {
        "ordinary": "IDM", "acc": "ACC", "cacc": "CACC", "cacc_follower": "CACC",
    }  # fmt: skip
    assert (vtypes["cacc"]["tau"], vtypes["cacc_follower"]["tau"]) == ("1.1", "0.8")
    assert vtypes["cacc_follower"]["tauCACCToACC"] == "1.1"
    r = simulate(config)
    assert r.runs["model"].to_pylist() == ["IDM+ACC/CACC"]
    con = connect(r)
    counts = dict(con.execute("select kind, count(*) from events group by 1").fetchall())
    assert counts["depart"] == counts["arrive"] > 50
    assert "collision" not in counts and "teleport" not in counts
    assert counts["platoon_join"] > 0
    assert con.execute(
        "select count(*) from steps where cast(platoon_role as varchar) = 'follower' "
        "and cast(cf_mode as varchar) <> 'cacc_follower'"
    ).fetchone() == (0,)


def test_vehicle_numbers_follow_the_trip_list_then_first_seen() -> None:
    from simulators.sumo.scenario import Trip
    from simulators.sumo.tables import VehIds

    trips = [Trip("main.0", 0.0, "A", ("m0",)), Trip("J2_ns.0", 1.0, "other", ("x",))]
    trips.append(Trip("main.1", 2.0, "B", ("m0",)))
    ids = VehIds(trips)
    # SUMO-created vehicles (not in the list) continue the numbering when first seen
    got = [ids(v) for v in ("main.1", "rerouted.7", "main.0", "extra", "rerouted.7", "J2_ns.0")]
    assert got == [2, 3, 0, 4, 3, 1]
    assert ids("") is None and ids(None) is None
    assert ids.label("extra") == "4"


# ---------------------------------------------------------------- against SUMO's tripinfo


@pytest.fixture(scope="module")
def with_tripinfo(tmp_path_factory: pytest.TempPathFactory, cache_dir: Path, short):
    """A 3-minute 50 % CACC run with SUMO's own --tripinfo-output of the same run (the
    benchmark hook of run_one), and the project's vehicle_trips view over its events."""
    import re
    import xml.etree.ElementTree as ET

    from pipeline.sql.catalog import connect_tables
    from simulators.sumo.run import run_one

    out = tmp_path_factory.mktemp("tripinfo") / "ti.xml"
    config = short(cache_dir, share=0.5, kind="cacc", platoon_links="base")
    row, _steps, events, _warnings = run_one(config, 0, extra_args=("--tripinfo-output", str(out)))
    runs = pa.Table.from_pylist([row], schema=SIM_RUNS_SCHEMA)
    con = connect_tables(runs, events=events)
    query = (
        "select v.*, e.detail from vehicle_trips v join events e "
        "on e.run_id = v.run_id and e.veh_id = v.veh_id and e.kind = 'depart' order by v.veh_id"
    )
    trips = con.sql(query).to_arrow_table().to_pylist()
    for trip in trips:
        trip["sumo_id"] = re.search(r"sumo_id=([^;]*)", trip["detail"]).group(1)
    tripinfo = {t.get("id"): t.attrib for t in ET.parse(out).getroot().iter("tripinfo")}
    return trips, tripinfo, con


def test_vehicle_trips_equal_sumos_tripinfo(with_tripinfo) -> None:
    """Every vehicle SUMO reports as arrived is a vehicle_trips row, with SUMO's duration as
    its travel time and SUMO's vType (no platoon follower type: the class) as its vtype."""
    trips, tripinfo, con = with_tripinfo
    assert len(tripinfo) > 200
    assert sorted(t["sumo_id"] for t in trips) == sorted(tripinfo)
    for trip in trips:
        sumo = tripinfo[trip["sumo_id"]]
        assert trip["travel_s"] == pytest.approx(float(sumo["duration"]), abs=1e-6), trip
        assert trip["vtype"] == sumo["vType"].removesuffix("_follower"), trip
    # Table 6's cells (travel_times.sql) are the means of SUMO's durations per route and class
    cells = {
        r["class"]: r for r in con.sql("select * from travel_times").to_arrow_table().to_pylist()
    }
    for route in ("A", "B"):
        on_route = [t for t in trips if t["route"] == route]
        for cls, members in (
            ("all", on_route),
            ("ordinary", [t for t in on_route if t["vtype"] == "ordinary"]),
            ("equipped", [t for t in on_route if t["vtype"] != "ordinary"]),
        ):
            durations = [float(tripinfo[t["sumo_id"]]["duration"]) for t in members]
            assert len(durations) >= 3, (route, cls)
            mean = sum(durations) / len(durations)
            assert cells[cls][f"{route.lower()}_cacc_s"] == pytest.approx(mean, abs=0.051)


def test_insertion_delay_equals_sumos_depart_delay(with_tripinfo) -> None:
    trips, tripinfo, _ = with_tripinfo
    for trip in trips:
        sumo = tripinfo[trip["sumo_id"]]
        assert trip["depart_t"] == pytest.approx(float(sumo["depart"]), abs=1e-6), trip
        assert trip["delay_s"] == pytest.approx(float(sumo["departDelay"]), abs=1e-6), trip
