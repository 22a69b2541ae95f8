"""A standard SUMO scenario (.sumocfg) runs as SUMO would run it, with acclab's log.

The scenario is built here with the SUMO tools of the wheel: a 3x3 grid of signals
(netgenerate), random trips (randomTrips.py), a route file with a named route, a route
distribution, flows and explicit vehicles, and an additional file with its own signal
program and a detector writing a file. Expectations come from SUMO's own run of the same
file (tripinfo, vehroute output) and from the hand-written demand.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import pytest
import sumolib

from eventlog.schema import SimulationResult
from simulators.sumo import ScenarioError, SumoConfig, build_scenario, simulate
from simulators.sumo.sumocfg import select_platoon_links
from simulators.sumo.sumocfg_options import first_error

DEMAND_S = 300.0
ROUTES = """<routes>
  <vType id="car" vClass="passenger"/>
  <vType id="bus" vClass="bus"/>
  <route id="westeast" edges="A1B1 B1C1"/>
  <routeDistribution id="north">
    <route id="n1" edges="B0B1 B1B2" probability="0.5"/>
    <route id="n2" edges="B0B1 B1A1" probability="0.5"/>
  </routeDistribution>
  <flow id="fw" begin="0" end="300" period="20" route="westeast"/>
  <flow id="fn" begin="0" end="300" number="10" route="north"/>
  <flow id="ft" begin="0" end="300" vehsPerHour="60" from="C0C1" to="C1B1"/>
  <vehicle id="v0" depart="1" route="westeast" type="car"/>
  <vehicle id="bus0" depart="2" type="bus"><route edges="A0A1 A1B1"/></vehicle>
  <vehicle id="v9" depart="5"><route edges="A0A1 A1B1"/></vehicle>
</routes>
"""
# Hand count of the cars above: fw every 20 s in [0, 300) = 15, fn 10, ft 60 veh/h for
# 300 s = 5, v0, v9; randomTrips: one trip every 3 s = 100. bus0 runs too (as a bus).
N_CARS = 15 + 10 + 5 + 2 + 100
N_VEHICLES = N_CARS + 1
N_WESTEAST = 15 + 1
N_NORTH = 10
# B1's program: 20 s for the first stream (the net's own plan gives 42 s).
ADDITIONAL = """<additional>
  <tlLogic id="B1" type="static" programID="acclab_test" offset="0">
    <phase duration="20" state="GGgrrrGGgrrr"/>
    <phase duration="4" state="yyyrrryyyrrr"/>
    <phase duration="60" state="rrrGGgrrrGGg"/>
    <phase duration="4" state="rrryyyrrryyy"/>
  </tlLogic>
  <inductionLoop id="own_loop" lane="A1B1_0" pos="10" period="60" file="loop.out.xml"/>
</additional>
"""
SUMOCFG = """<configuration>
  <input>
    <net-file value="{net}"/>
    {routes}
    <additional-files value="tls.add.xml"/>
  </input>
  <time><begin value="0"/><end value="0:05:00"/></time>
</configuration>
"""


def _tool(*args: str, cwd: Path) -> None:
    subprocess.run(list(args), cwd=cwd, check=True, capture_output=True)


def _sumocfg(directory: Path, name: str, routes: str, net: str = "grid.net.xml") -> Path:
    route_line = f'<route-files value="{routes}"/>' if routes else ""
    path = directory / name
    path.write_text(SUMOCFG.format(net=net, routes=route_line))
    return path


@pytest.fixture(scope="module")
def grid(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The scenario directory with grid.sumocfg (and named.sumocfg + its acclab.json)."""
    import sumo

    d = tmp_path_factory.mktemp("grid")
    _tool(
        sumolib.checkBinary("netgenerate"),
        "--grid",
        "--grid.number",
        "3",
        "--grid.length",
        "200",
        "--default-junction-type",
        "traffic_light",
        "--default.lanenumber",
        "1",
        "--no-turnarounds",
        "true",
        "-o",
        "grid.net.xml",
        cwd=d,
    )
    random_trips = Path(sumo.SUMO_HOME) / "tools" / "randomTrips.py"
    _tool(
        sys.executable,
        str(random_trips),
        "-n",
        "grid.net.xml",
        "-e",
        str(DEMAND_S),
        "-p",
        "3",
        "--seed",
        "1",
        "-o",
        "grid.trips.xml",
        cwd=d,
    )
    (d / "routes.rou.xml").unlink(missing_ok=True)  # randomTrips' own routing
    (d / "my.rou.xml").write_text(ROUTES)
    (d / "tls.add.xml").write_text(ADDITIONAL)
    _sumocfg(d, "grid.sumocfg", "my.rou.xml,grid.trips.xml")
    _sumocfg(d, "named.sumocfg", "my.rou.xml,grid.trips.xml")
    (d / "named.acclab.json").write_text(json.dumps({"routes": {"A": ["A1B1", "B1C1"]}}))
    return d


@pytest.fixture(scope="module")
def sumo_reference(grid: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """SUMO's own run of grid.sumocfg (until empty): tripinfo ids and each vehicle's route."""
    out = tmp_path_factory.mktemp("reference")
    work = out / "scenario"
    shutil.copytree(grid, work)  # SUMO writes the additional file's output beside it
    cmd = [sumolib.checkBinary("sumo"), "-c", str(work / "grid.sumocfg"), "--end", "-1"]
    cmd += ["--tripinfo-output", str(out / "ti.xml"), "--vehroute-output", str(out / "vr.xml")]
    cmd += ["--no-step-log", "true", "--no-warnings", "true"]
    subprocess.run(cmd, check=True, capture_output=True)
    trips = {t.get("id"): t for t in ET.parse(out / "ti.xml").getroot().iter("tripinfo")}
    routes = {
        v.get("id"): v.find("route").get("edges", "").split()  # type: ignore[union-attr]
        for v in ET.parse(out / "vr.xml").getroot().iter("vehicle")
    }
    return {"trips": trips, "routes": routes}


def _config(grid: Path, name: str = "grid.sumocfg", **kw: object) -> SumoConfig:
    base: dict[str, object] = {"scenario": grid / name, "cache_dir": grid.parent / "cache"}
    base.update(kw)
    return SumoConfig(**base)


@pytest.fixture(scope="module")
def cacc_run(grid: Path) -> tuple[SimulationResult, list[str]]:
    before = sorted(p.name for p in grid.iterdir())
    r = simulate(_config(grid, share=0.5, kind="cacc", platoon_links=("A1B1", "B1C1", "B0B1")))
    return r, before


def _kinds(r: SimulationResult) -> Counter[str]:
    return Counter(r.events.column("kind").to_pylist())


def test_time_settings_become_the_duration(grid: Path) -> None:
    c = _config(grid)
    assert c.duration_s == DEMAND_S  # the file's end 0:05:00
    assert c.max_time_s == DEMAND_S + 7200.0
    assert c.scenario_name == f"{grid.name}-grid"  # directory and file stem
    assert _config(grid, duration_s=120.0).duration_s == 120.0  # the user's value wins


def test_vehicles_as_sumo_runs_them(
    grid: Path, cacc_run: tuple[SimulationResult, list[str]], sumo_reference: dict[str, object]
) -> None:
    r, _ = cacc_run
    ev = r.events.to_pylist()
    # veh_id is an integer index; the depart event keeps SUMO's own id (sumo_id=...)
    sumo_id = {
        e["veh_id"]: dict(kv.split("=", 1) for kv in e["detail"].split(";"))["sumo_id"]
        for e in ev
        if e["kind"] == "depart"
    }
    departed = set(sumo_id.values())
    arrived = {sumo_id[e["veh_id"]] for e in ev if e["kind"] == "arrive"}
    sumo_trips = sumo_reference["trips"]
    assert isinstance(sumo_trips, dict)
    assert len(departed) == N_VEHICLES
    assert departed == set(sumo_trips)  # the same vehicle ids as SUMO's own tripinfo
    assert arrived == departed
    assert r.runs.column("scenario").to_pylist() == [f"{grid.name}-grid"]
    classes = Counter(e["vtype"] for e in ev if e["kind"] == "depart")
    assert set(classes) == {"ordinary", "cacc"}
    assert _kinds(r)["platoon_join"] > 0  # the manager runs on the given edges


def test_detectors_at_every_signalized_approach(
    grid: Path,
    cacc_run: tuple[SimulationResult, list[str]],
    sumo_reference: dict[str, object],
) -> None:
    r, _ = cacc_run
    net = sumolib.net.readNet(str(grid / "grid.net.xml"))
    approach_lanes = {c[0].getID() for tls in net.getTrafficLights() for c in tls.getConnections()}
    assert len(net.getTrafficLights()) == 9
    routes = sumo_reference["routes"]
    assert isinstance(routes, dict)
    # Every approach lane some car leaves through a signal in SUMO's own run (one lane per
    # edge here) must show detector events.
    crossed = {f"{e}_0" for v, edges in routes.items() if v != "bus0" for e in edges[:-1]}
    expected = crossed & approach_lanes
    ev = r.events.to_pylist()
    lanes = {e["detail"].split("lane=")[1] for e in ev if e["kind"] == "detector"}
    assert len(expected) >= 12
    assert expected <= lanes <= approach_lanes
    by_lane = Counter(e["detail"].split("lane=")[1] for e in ev if e["kind"] == "detector")
    assert by_lane["A1B1_0"] >= N_WESTEAST  # every westeast car crosses B1 from A1B1


def test_scenario_signal_program_is_kept(cacc_run: tuple[SimulationResult, list[str]]) -> None:
    r, _ = cacc_run
    b1 = [
        (e["t"], e["detail"].split(";")[1])
        for e in r.events.to_pylist()
        if e["kind"] == "signal" and e["source"] == "B1"
    ]
    starts = [t for t, state in b1 if state == "state=GGgrrrGGgrrr"]
    assert starts[:3] == pytest.approx([0.0, 88.1, 176.1], abs=0.15)  # 20 + 4 + 60 + 4 s


def test_no_file_written_beside_the_scenario(
    grid: Path, cacc_run: tuple[SimulationResult, list[str]]
) -> None:
    _, before = cacc_run
    assert sorted(p.name for p in grid.iterdir()) == before
    assert "loop.out.xml" not in before


def test_travel_time_classes(grid: Path, cacc_run, connect) -> None:
    r, _ = cacc_run
    con = connect(r)
    rows = con.sql(
        "select route, n_departed, n_arrived, mean_travel_time_s from run_travel_times"
        " where vtype = 'all'"
    ).to_arrow_table()
    got = {row["route"]: row for row in rows.to_pylist()}
    assert got["westeast"]["n_departed"] == N_WESTEAST  # the scenario's route id
    assert got["north"]["n_departed"] == N_NORTH  # the route distribution's id
    assert got["other"]["n_departed"] == N_VEHICLES - N_WESTEAST - N_NORTH
    net = sumolib.net.readNet(str(grid / "grid.net.xml"))
    free_s = sum(net.getEdge(e).getLength() / net.getEdge(e).getSpeed() for e in ("A1B1", "B1C1"))
    assert free_s < got["westeast"]["mean_travel_time_s"] < free_s + 120.0


def test_user_named_route_in_travel_times(grid: Path, connect) -> None:
    """named.acclab.json names route A (A1B1, B1C1): travel_times.sql fills its A columns
    with every car that drove both edges (seen on them in the steps log)."""
    r = simulate(_config(grid, "named.sumocfg", share=0.5, kind="acc"))
    con = connect(r)
    rows = {
        row["class"]: row
        for row in con.sql("select * from travel_times").to_arrow_table().to_pylist()
    }
    seen: dict[str, set[str]] = {}
    for v, edge in zip(
        r.steps.column("veh_id").to_pylist(), r.steps.column("edge").to_pylist(), strict=True
    ):
        seen.setdefault(v, set()).add(edge)
    on_a = {v for v, edges in seen.items() if {"A1B1", "B1C1"} <= edges}
    assert len(on_a) > N_WESTEAST  # some random trips take A too
    assert rows["all"]["vehicles_per_run_a"] == len(on_a)
    assert rows["all"]["a_acc_s"] > 0 and rows["all"]["b_acc_s"] is None
    dep = [e for e in r.events.to_pylist() if e["kind"] == "depart"]
    assert {e["veh_id"] for e in dep if e["detail"].startswith("route=A;")} == on_a
    labels = Counter(e["detail"].split(";")[0] for e in dep)
    assert labels["route=north"] == N_NORTH  # not containing A: the scenario's id
    assert "route=westeast" not in labels  # the user's name wins


def test_scenario_input_files(grid: Path) -> None:
    names = [p.name for p in _config(grid, "named.sumocfg").input_files()]
    assert names == [
        "named.sumocfg",
        "grid.net.xml",
        "my.rou.xml",
        "grid.trips.xml",
        "tls.add.xml",
        "named.acclab.json",
    ]
    assert SumoConfig().input_files() == []


def test_missing_net_file(grid: Path) -> None:
    cfg = _sumocfg(grid.parent, "nonet.sumocfg", "", net="nope.net.xml")
    with pytest.raises(ScenarioError) as err:
        build_scenario(_config(grid, scenario=cfg))
    msg = str(err.value)
    assert "nope.net.xml' is not accessible (No such file or directory)" in msg  # SUMO's line
    assert "\n" not in msg


def test_unreadable_net(tmp_path: Path) -> None:
    (tmp_path / "bad.net.xml").write_text("garbage\n")
    cfg = _sumocfg(tmp_path, "bad.sumocfg", "", net="bad.net.xml")
    (tmp_path / "tls.add.xml").write_text("<additional/>")
    with pytest.raises(ScenarioError, match=r"SUMO cannot load the net of bad\.sumocfg") as err:
        build_scenario(SumoConfig(scenario=cfg, cache_dir=tmp_path))
    assert "invalid document structure" in str(err.value)  # SUMO's parser
    assert "\n" not in str(err.value)


def test_no_routes(grid: Path, tmp_path: Path) -> None:
    cfg = _sumocfg(tmp_path, "empty.sumocfg", "", net=str(grid / "grid.net.xml"))
    (tmp_path / "tls.add.xml").write_text("<additional/>")
    with pytest.raises(ScenarioError, match=r"empty\.sumocfg has no route-files"):
        build_scenario(SumoConfig(scenario=cfg, cache_dir=tmp_path))


def test_broken_route_file_and_missing_sumocfg(grid: Path, tmp_path: Path) -> None:
    (tmp_path / "bad.rou.xml").write_text("<routes><vehicle")
    (tmp_path / "tls.add.xml").write_text("<additional/>")
    cfg = _sumocfg(tmp_path, "r.sumocfg", "bad.rou.xml", net=str(grid / "grid.net.xml"))
    with pytest.raises(ScenarioError, match=r"duarouter cannot route r\.sumocfg") as err:
        build_scenario(SumoConfig(scenario=cfg, cache_dir=tmp_path))
    assert "unexpected end of input In file" in str(err.value)
    with pytest.raises(ScenarioError, match="Could not access configuration"):
        build_scenario(SumoConfig(scenario=tmp_path / "absent.sumocfg", cache_dir=tmp_path))


def test_first_error_joins_continuation_lines() -> None:
    out = "Warning: x\nError: unexpected end\n In file 'a.xml'\n At line 3.\nQuitting (on error).\n"
    assert first_error(out) == "unexpected end In file 'a.xml' At line 3."
    assert first_error("Success.\n") is None


def _row(tls: str, approach: str, clears: bool, residual: int, max_h: int) -> dict:
    return {
        "tls": tls,
        "approach": approach,
        "clears": clears,
        "residual_veh": residual,
        "max_halting_veh": max_h,
    }


def test_select_platoon_links_on_a_hand_made_queue_table() -> None:
    rows = [
        # J1: m0 clears 1 of 2 cycles; its cross street always clears
        _row("J1", "m0", True, 0, 10),
        _row("J1", "m0", False, 3, 14),
        _row("J1", "c1", True, 0, 4),
        _row("J1", "c1", True, 0, 5),
        # J2: the bottleneck: m1 never clears, its cross street c2 once
        _row("J2", "m1", False, 12, 38),
        _row("J2", "m1", False, 15, 38),
        _row("J2", "c2", False, 1, 6),
        _row("J2", "c2", True, 0, 5),
        # J3: no queue at all
        _row("J3", "m2", True, 0, 0),
    ]
    assert select_platoon_links(rows) == ("c2", "m1")  # the saturated approaches of J2
    assert select_platoon_links(rows, min_uncleared_share=0.5) == ("m1",)
    assert select_platoon_links(rows, n_signals=2) == ("c2", "m0", "m1")
    assert select_platoon_links(rows, n_signals=3) == ("c2", "m0", "m1")  # J3 never queued
    # Equal uncleared shares: the larger mean residual queue ranks first.
    tie = [_row("K1", "a", False, 2, 9), _row("K2", "b", False, 5, 7)]
    assert select_platoon_links(tie) == ("b",)
    # Nothing uncleared anywhere: the worst approach (max halting) of the top signal.
    calm = [_row("K1", "a", True, 0, 3), _row("K1", "b", True, 0, 8), _row("K2", "c", True, 0, 5)]
    assert select_platoon_links(calm) == ("b",)
    assert select_platoon_links([]) == ()


def test_auto_links_only_where_no_platoon_forms(grid: Path) -> None:
    assert _config(grid, platoon_links="auto", share=0.5, kind="acc").platoon_links == "auto"
    assert _config(grid, platoon_links="auto", share=0.0, kind="cacc").share == 0.0
    with pytest.raises(ValueError, match="must be resolved to an edge list"):
        _config(grid, platoon_links="auto", share=0.5, kind="cacc")


def test_auto_links_from_the_zero_percent_run(grid: Path, tmp_path: Path, connect) -> None:
    """The pipeline step for ``platoon_links="auto"``: a 0 % run with a steps log, its
    queue_lengths rows, the selection, then a CACC run with the chosen edges. A heavy flow
    (1200 veh/h) on an approach that B1's scenario program serves 20 s of 88 s (about 400
    veh/h) must be the one chosen."""
    net = sumolib.net.readNet(str(grid / "grid.net.xml"))
    b1 = next(t for t in net.getTrafficLights() if t.getID() == "B1")
    short = sorted(
        (c[0].getEdge().getID(), c[1].getEdge().getID())
        for c in b1.getConnections()
        if c[2] in (0, 1, 2, 6, 7, 8)  # the GGg of the 20 s phase
    )
    in_edge, out_edge = short[0]
    for name in ("grid.net.xml", "tls.add.xml"):
        shutil.copy(grid / name, tmp_path / name)
    (tmp_path / "heavy.rou.xml").write_text(
        f'<routes><flow id="h" begin="0" end="300" period="3">'
        f'<route edges="{in_edge} {out_edge}"/></flow></routes>'
    )
    cfg = _sumocfg(tmp_path, "heavy.sumocfg", "heavy.rou.xml")
    zero = simulate(SumoConfig(scenario=cfg, cache_dir=tmp_path, share=0.0))
    rows = connect(zero).sql("select * from queue_lengths").to_arrow_table().to_pylist()
    links = select_platoon_links(rows)
    assert links == (in_edge,)
    cacc = SumoConfig(scenario=cfg, cache_dir=tmp_path, share=0.5, kind="cacc", platoon_links=links)
    assert cacc.platoon_links == (in_edge,)  # recorded in the run's config
    joins = [e for e in simulate(cacc).events.to_pylist() if e["kind"] == "platoon_join"]
    edges = {dict(kv.split("=", 1) for kv in e["detail"].split(";"))["edge"] for e in joins}
    assert edges == {in_edge}
    assert len(joins) >= 10


def _cli(data_dir: Path, *args: str):
    from typer.testing import CliRunner

    import cli

    return CliRunner().invoke(cli.app, ["--data-dir", str(data_dir), *args])


@pytest.mark.slow
def test_cli_runs_a_sumocfg_and_its_study_with_automatic_links(grid: Path, tmp_path: Path):
    """`run sumo --scenario x.sumocfg`, then `reproduce arterial --scenario x.sumocfg`: the 0 %
    runs' queue table picks the platoon links (the heavy approach), which the CACC configs
    record as an explicit edge list."""
    r = _cli(tmp_path / "d", "run", "sumo", "--scenario", str(grid / "grid.sumocfg"),
             "--set", "share=0.5", "--set", "kind=acc", "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    assert {row["route"] for row in rows} >= {"all"} and all(row["n_arrived"] > 0 for row in rows)
    # the hand-written demand of the grid (see N_CARS): every vehicle departs and arrives
    every = {row["route"]: row for row in rows if row["vtype"] == "all"}
    assert every["all"]["n_departed"] == every["all"]["n_arrived"] == N_VEHICLES
    net = sumolib.net.readNet(str(grid / "grid.net.xml"))
    b1 = next(t for t in net.getTrafficLights() if t.getID() == "B1")
    in_edge, out_edge = sorted(
        (c[0].getEdge().getID(), c[1].getEdge().getID())
        for c in b1.getConnections()
        if c[2] in (0, 1, 2, 6, 7, 8)
    )[0]
    scen = tmp_path / "heavy"
    scen.mkdir()
    for name in ("grid.net.xml", "tls.add.xml"):
        shutil.copy(grid / name, scen / name)
    (scen / "heavy.rou.xml").write_text(
        f'<routes><flow id="h" begin="0" end="300" period="3">'
        f'<route edges="{in_edge} {out_edge}"/></flow></routes>'
    )
    cfg = _sumocfg(scen, "heavy.sumocfg", "heavy.rou.xml")
    r = _cli(tmp_path / "d", "reproduce", "arterial", "--scenario", str(cfg), "--seed", "1",
             "--share", "0.5", "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    listed = json.loads(_cli(tmp_path / "d", "studies", "-f", "json").stdout)
    (study,) = [row["study"] for row in listed if row["study"].startswith("arterial-heavy-")]
    r = _cli(tmp_path / "d", "sql", "select distinct json_extract_string(config_json, "
             "'$.platoon_links') as links from runs where kind = 'cacc' and share > 0",
             "--study", study, "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    assert [json.loads(row["links"]) for row in json.loads(r.stdout)] == [[in_edge]]


def test_cli_bad_sumocfg_is_one_line(grid: Path, tmp_path: Path) -> None:
    r = _cli(tmp_path / "d", "run", "sumo", "--scenario", str(tmp_path / "missing.sumocfg"))
    assert r.exit_code == 2 and "does not exist" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    empty = _sumocfg(tmp_path, "empty.sumocfg", "")
    shutil.copy(grid / "grid.net.xml", tmp_path / "grid.net.xml")
    r = _cli(tmp_path / "d", "run", "sumo", "--scenario", str(empty))
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1, r.output
    assert "Traceback" not in r.output
    assert not (tmp_path / "d" / "store").exists() or not any(
        p for p in (tmp_path / "d" / "store").iterdir() if not p.name.startswith(".")
    )
