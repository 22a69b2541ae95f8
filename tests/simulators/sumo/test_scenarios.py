"""A user's scenario at 0 % is the scenario as SUMO runs it; what acclab changes is said.

The scenario is built here with the wheel's tools: a 3x3 signalized grid with sidewalks
(netgenerate), random trips with a late begin (15:00, randomTrips.py) typed round-robin
as three car types, a truck and a motorbike, and a route file with a bicycle flow, a flow
of ``ignoring`` cars on a named route, a flow of a vTypeDistribution, a bus with a bus
stop, a car with a parking stop and a pedestrian. The route file declares SUMO's schema
and carries an attribute the schema does not know, so it loads only with the file's
``xml-validation never``; its file list has a blank after the comma. Expectations come
from plain ``sumo`` on the same file (tripinfo, same seed and step length), from the
hand-written demand and from the wheel's own ``tools/game/cross`` example.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import pytest
import sumolib

from eventlog.schema import SimulationResult
from pipeline.run.assignments import parse_sets
from simulators.sumo import SumoConfig, build_scenario, simulate
from simulators.sumo.scenario import Scenario

BEGIN_S = 54000.0  # 15:00:00
DEMAND_S = 300.0
SEED = 1
TYPES = ("car", "idmcar", "car", "truck", "car", "moto", "idmcar", "car")
VTYPES = """<additional>
  <vType id="car" vClass="passenger"/>
  <vType id="idmcar" vClass="passenger" carFollowModel="IDM" length="4.5" accel="2.0" tau="1.2"/>
  <vType id="truck" vClass="truck" length="12" maxSpeed="25" accel="1.0"/>
  <vType id="bus" vClass="bus" length="12"/>
  <vType id="moto" vClass="motorcycle" length="2.2"/>
  <vType id="ign" vClass="ignoring"/>
  <vType id="bike" vClass="bicycle"/>
  <vTypeDistribution id="mix" vTypes="car idmcar truck moto" probabilities="0.5 0.3 0.1 0.1"/>
  <busStop id="bs" lane="A1B1_1" startPos="60" endPos="80"/>
  <parkingArea id="pa" lane="B1C1_1" startPos="40" endPos="100" roadsideCapacity="5"/>
</additional>
"""
SCHEMA = (
    'xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
    'xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/routes_file.xsd"'
)
DEMAND = f"""<routes {SCHEMA}>
  <route id="we" edges="A1B1 B1C1"/>
  <flow id="bikes" type="bike" begin="54000" end="54300" period="30" from="A0A1" to="A1A2"
        departPos="random" bogus="1"/>
  <flow id="ign" type="ign" begin="54000" end="54300" period="40" route="we"/>
  <flow id="mixflow" type="mix" begin="54000" end="54300" period="60" from="C0C1" to="C1B1"/>
  <person id="p0" depart="54005"><walk from="A0A1" to="A1B1"/></person>
  <vehicle id="bus0" type="bus" depart="54010">
    <route edges="A0A1 A1B1 B1C1"/><stop busStop="bs" duration="20"/>
  </vehicle>
  <vehicle id="park0" type="car" depart="54020">
    <route edges="A1B1 B1C1 C1C2"/><stop parkingArea="pa" duration="30"/>
  </vehicle>
</routes>
"""
# Hand count: bikes every 30 s in [0, 300) = 10, ign every 40 s = 8, mixflow every 60 s = 5,
# bus0, park0.
N_HAND = {"bikes": 10, "ign": 8, "mixflow": 5, "bus0": 1, "park0": 1}
SUMOCFG = """<configuration>
  <input>
    <net-file value="net.net.xml"/>
    <route-files value="trips.xml, {demand}"/>
    <additional-files value="vtypes.add.xml"/>
  </input>
  <time><begin value="15:00:00"/><end value="15:05:00"/><step-length value="0.1"/></time>
  <report><xml-validation value="never"/></report>
</configuration>
"""
PASSENGER = {"passenger", "private", "evehicle"}


def _tool(*args: str, cwd: Path) -> None:
    subprocess.run(list(args), cwd=cwd, check=True, capture_output=True)


@pytest.fixture(scope="module", autouse=True)
def _schemas() -> Iterator[None]:
    """SUMO validates XML against its schemas only where SUMO_HOME has them."""
    import sumo

    before = os.environ.get("SUMO_HOME")
    os.environ["SUMO_HOME"] = sumo.SUMO_HOME
    yield
    if before is None:
        del os.environ["SUMO_HOME"]
    else:
        os.environ["SUMO_HOME"] = before


@pytest.fixture(scope="module")
def multi(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The scenario directory; ``multi.sumocfg`` is its file."""
    import sumo

    d = tmp_path_factory.mktemp("multi")
    _tool(sumolib.checkBinary("netgenerate"), "--grid", "--grid.number", "3",
          "--grid.length", "200", "--default-junction-type", "traffic_light",
          "--default.lanenumber", "2", "--no-turnarounds", "true", "--sidewalks.guess", "true",
          "-o", "net.net.xml", cwd=d)  # fmt: skip
    random_trips = Path(sumo.SUMO_HOME) / "tools" / "randomTrips.py"
    _tool(sys.executable, str(random_trips), "-n", "net.net.xml", "-b", f"{BEGIN_S:g}",
          "-e", f"{BEGIN_S + DEMAND_S:g}", "-p", "2.5", "--seed", "2", "-o", "trips.xml",
          "--trip-attributes", 'type="X"', cwd=d)  # fmt: skip
    (d / "routes.rou.xml").unlink(missing_ok=True)
    n = iter(range(10**6))
    text = re.sub(r'type="X"', lambda _: f'type="{TYPES[next(n) % len(TYPES)]}"',
                  (d / "trips.xml").read_text())  # fmt: skip
    (d / "trips.xml").write_text(text)
    (d / "vtypes.add.xml").write_text(VTYPES)
    (d / "my demand.rou.xml").write_text(DEMAND)
    (d / "multi.sumocfg").write_text(SUMOCFG.format(demand="my%20demand.rou.xml"))
    return d


def _config(d: Path, **kw: object) -> SumoConfig:
    base: dict[str, object] = {
        "scenario": d / "multi.sumocfg",
        "cache_dir": d.parent / "cache",
        "record_every_s": 0.0,
        "seed": SEED,
    }
    base.update(kw)
    return SumoConfig(**base)


def _detail(text: str) -> dict[str, str]:
    return dict(kv.split("=", 1) for kv in text.split(";"))


def _trips(r: SimulationResult) -> dict[str, dict[str, object]]:
    """SUMO id -> depart fields, depart t, arrive t."""
    ev = r.events.to_pylist()
    out: dict[str, dict[str, object]] = {}
    by_num = {}
    for e in ev:
        if e["kind"] == "depart":
            d = _detail(e["detail"])
            by_num[e["veh_id"]] = d["sumo_id"]
            out[d["sumo_id"]] = {**d, "depart_t": e["t"], "vtype": e["vtype"]}
    for e in ev:
        if e["kind"] == "arrive":
            out[by_num[e["veh_id"]]]["arrive_t"] = e["t"]
    return out


@pytest.fixture(scope="module")
def plain_sumo(multi: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, ET.Element]:
    """Plain ``sumo`` on the scenario, at acclab's seed and step length, until empty."""
    out = tmp_path_factory.mktemp("plain") / "ti.xml"
    cmd = [sumolib.checkBinary("sumo"), "-c", str(multi / "multi.sumocfg"), "--end", "-1",
           "--seed", str(SEED), "--step-length", "0.1", "--tripinfo-output", str(out),
           "--no-step-log", "true", "--no-warnings", "true"]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True)
    return {t.get("id", ""): t for t in ET.parse(out).getroot().iter("tripinfo")}


@pytest.fixture(scope="module")
def zero(multi: Path) -> SimulationResult:
    return simulate(_config(multi))


@pytest.mark.slow
def test_zero_percent_keeps_every_vehicle_and_sumos_travel_times(
    zero: SimulationResult, plain_sumo: dict[str, ET.Element]
) -> None:
    trips = _trips(zero)
    assert set(trips) == set(plain_sumo)  # buses, trucks, motorbikes, bicycles, parking...
    assert all("arrive_t" in t for t in trips.values())
    for flow, n in N_HAND.items():
        assert sum(1 for v in trips if v == flow or v.startswith(f"{flow}.")) == n, flow
    ours = statistics.mean(float(t["arrive_t"]) - float(t["depart_t"]) for t in trips.values())
    sumo_s = statistics.mean(float(t.get("duration", "nan")) for t in plain_sumo.values())
    assert abs(ours - sumo_s) / sumo_s < 0.05, (ours, sumo_s)
    # each vehicle keeps its vType (a distribution's members are drawn by duarouter instead)
    for v, t in plain_sumo.items():
        if not v.startswith("mixflow"):
            assert trips[v]["vtype_id"] == t.get("vType"), v
    assert zero.warnings == ()  # nothing to change: same step length, no outputs


def test_depart_fields(zero: SimulationResult, plain_sumo: dict[str, ET.Element]) -> None:
    trips = _trips(zero)
    bus = trips["bus0"]
    assert (bus["vtype_id"], bus["vclass"], bus["route_id"]) == ("bus", "bus", "")
    assert (bus["from"], bus["to"], float(str(bus["length_m"]))) == ("A0A1", "B1C1", 12.0)
    ign = trips["ign.0"]
    assert (ign["vclass"], ign["route_id"], ign["route"]) == ("ignoring", "we", "we")
    assert float(str(trips["bikes.0"]["length_m"])) == 1.6  # SUMO's default bicycle
    assert trips["bikes.0"]["vclass"] == "bicycle"
    for v, t in trips.items():
        assert "@" not in str(t["vtype_id"]), v
        assert {"route", "class", "scheduled_s", "sumo_id"} <= set(t), v
        if v.startswith("mixflow"):
            assert t["vtype_id"] in ("car", "idmcar", "truck", "moto")
    trucks = [v for v, t in trips.items() if t["vtype_id"] == "truck"]
    assert trucks and all(float(str(trips[v]["length_m"])) == 12.0 for v in trucks)


def test_late_begin_is_the_start(zero: SimulationResult, plain_sumo) -> None:
    """Nothing before 15:00 is simulated: t counts from the scenario's begin, the demand
    period is end - begin, and the insertion times are SUMO's less the begin."""
    run = zero.runs.to_pylist()[0]
    assert '"duration_s":300.0' in run["config_json"]
    t = zero.events.column("t").to_pylist()
    assert min(t) >= 0.0 and max(t) == run["duration_s"] < 1500.0
    trips = _trips(zero)
    first = min(float(str(x["scheduled_s"])) for x in trips.values())
    assert first == 0.0
    assert math.isclose(
        float(str(trips["bus0"]["depart_t"])),
        float(plain_sumo["bus0"].get("depart", "nan")) - BEGIN_S + 0.1,
        abs_tol=1e-6,
    )


def test_equipped_are_a_share_of_the_passenger_cars(multi: Path) -> None:
    r = simulate(_config(multi, share=0.5, kind="cacc", platoon_links=("B1C1", "A1A0")))
    trips = _trips(r)
    equipped = [v for v, t in trips.items() if t["vtype"] == "cacc"]
    assert equipped and all(trips[v]["vclass"] in PASSENGER for v in equipped)
    eligible = [v for v, t in trips.items() if t["vclass"] in PASSENGER]
    assert 0.3 < len(equipped) / len(eligible) < 0.7
    assert trips["bus0"]["vtype"] == "ordinary"
    changed, *rest = r.warnings
    assert f"{len(equipped)} of {len(eligible)} vehicle(s) of vClass" in changed
    assert f"the other {len(trips) - len(equipped)} keep the scenario's vTypes" in changed
    joins = {
        _detail(d)["edge"]
        for k, d in zip(
            r.events.column("kind").to_pylist(), r.events.column("detail").to_pylist(), strict=True
        )
        if k == "platoon_join" and "role=follower" in d
    }
    idle = sorted({"B1C1", "A1A0"} - joins)
    assert bool(rest) == bool(idle)
    if idle:
        assert rest[0].endswith(", ".join(idle))


def test_cacc_without_links_is_one_warning(multi: Path) -> None:
    r = simulate(_config(multi, share=0.3, kind="cacc", platoon_links="none", duration_s=60.0))
    (line,) = [w for w in r.warnings if "platoon" in w]
    assert "no platoon can form" in line


def test_paper_cars_on_request(multi: Path, plain_sumo: dict[str, ET.Element]) -> None:
    """vehicle_types "paper": the old reading, every car the paper's car, the rest left out
    and counted in the warning."""
    r = simulate(_config(multi, vehicle_types="paper"))
    trips = _trips(r)
    cars = {v for v, t in plain_sumo.items() if t.get("vType") in ("car", "idmcar", "truck")}
    drawn = {v for v in plain_sumo if v.startswith("mixflow")}  # duarouter draws these types
    assert set(trips) - drawn == cars - drawn
    assert all(t["vtype_id"] in ("ordinary", "acc", "cacc") for t in trips.values())
    (line,) = r.warnings
    assert f"{len(trips)} vehicle(s) run as the paper's car" in line
    assert f"{len(plain_sumo) - len(trips)} vehicle(s) left out" in line
    assert "vClass bus" in line and "vClass bicycle" in line and "1 person" in line


def test_file_lists_as_sumo_reads_them(multi: Path) -> None:
    """Blanks after commas and %20 are read as SUMO reads them; the demand's schema error
    passes because the file's xml-validation reaches duarouter (it fails without)."""
    s = build_scenario(_config(multi, duration_s=60.0))
    assert isinstance(s, Scenario) and s.begin_s == BEGIN_S
    assert any(tr.veh_id.startswith("bikes.") for tr in s.trips)
    proc = subprocess.run(
        [sumolib.checkBinary("duarouter"), "-n", "net.net.xml", "-r", "my demand.rou.xml",
         "-a", "vtypes.add.xml", "-o", os.devnull],
        cwd=multi, capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode != 0  # the control: the schema rejects the flow


def test_names_from_directory_and_file(tmp_path: Path) -> None:
    for sub in ("north", "south"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "run.sumocfg").write_text(
            f"<configuration><!-- {sub} --></configuration>"
        )
    a = SumoConfig(scenario=tmp_path / "north" / "run.sumocfg", cache_dir=tmp_path)
    b = SumoConfig(scenario=tmp_path / "south" / "run.sumocfg", cache_dir=tmp_path)
    assert (a.scenario_name, b.scenario_name) == ("north-run", "south-run")
    assert a.identity_digest() != b.identity_digest()


def test_numeric_edge_ids_stay_strings() -> None:
    one = SumoConfig(**parse_sets(["platoon_links=85"]))
    many = SumoConfig(**parse_sets(['platoon_links=[85, -12, "E1"]']))
    assert one.platoon_links == ("85",) and many.platoon_links == ("85", "-12", "E1")
    s = Scenario("n", Path("x.net.xml"), (), (), frozenset({"85", "86"}))
    assert s.platoon_edges(one.platoon_links) == frozenset({"85"})


def test_game_example_cross(tmp_path: Path) -> None:
    """The wheel's tools/game/cross: a vTypeDistribution named DEFAULT_VEHTYPE, period
    flows, a step length of 0.2 s and xml-validation never. Its first 60 s of demand
    run vehicle for vehicle (hand count from the flows), and the step length is said."""
    import sumo

    game = Path(sumo.SUMO_HOME) / "tools" / "game"
    shutil.copytree(game / "cross", tmp_path / "cross")
    shutil.copy(game / "input_additional.add.xml", tmp_path)
    shutil.copy(game / "cross.sumocfg", tmp_path)
    r = simulate(SumoConfig(scenario=tmp_path / "cross.sumocfg", cache_dir=tmp_path / "c",
                            duration_s=60.0, record_every_s=0.0))  # fmt: skip
    expected = set()
    for flow in ET.parse(tmp_path / "cross" / "cross.rou.xml").getroot().iter("flow"):
        begin, period = float(flow.get("begin", "0")), float(flow.get("period", "1"))
        n = max(0, math.ceil((60.0 - begin) / period))
        expected |= {f"{flow.get('id')}.{i}" for i in range(n)}
    assert set(_trips(r)) == expected
    (line,) = r.warnings
    assert "step length 0.1 s (the scenario's 0.2 s)" in line
    assert "output option(s) of the scenario off" not in line  # its outputs are additionals
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["c", "cross", "cross.sumocfg", "input_additional.add.xml"]
    )  # no output file written beside the scenario


def test_cli_summary_counts_each_rows_teleports(multi: Path, tmp_path: Path) -> None:
    """`run sumo` on the scenario with a short time-to-teleport: each row's teleports are
    its own vehicles' (the vehicle-type rows add up to the run's total, SUMO's own
    statistic-output count), and each warning is one line on stderr."""
    import json

    from typer.testing import CliRunner

    import cli

    data = str(tmp_path / "d")
    r = CliRunner().invoke(cli.app, [
        "--data-dir", data, "run", "sumo", "--scenario", str(multi / "multi.sumocfg"),
        "--set", "share=0.5", "--set", "kind=acc", "--set", "time_to_teleport_s=4",
        "--set", "record_every_s=0", "-f", "json",
    ])  # fmt: skip
    assert r.exit_code == 0, r.output
    rows = {row["vtype"]: row for row in json.loads(r.stdout) if row["route"] == "all"}
    stats = CliRunner().invoke(cli.app, [
        "--data-dir", data, "sql", "-f", "json",
        "select detail from events where kind = 'sumo_statistics'",
    ])  # fmt: skip
    assert stats.exit_code == 0, stats.output
    total = int(_detail(json.loads(stats.stdout)[0]["detail"])["teleports"])
    assert total > 0 and rows["all"]["teleports"] == total
    assert rows["acc"]["teleports"] + rows["ordinary"]["teleports"] == total
    warnings = [ln for ln in r.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 1 and "run as ACC" in warnings[0]


def test_scenario_route_file_retypes_only_the_equipped() -> None:
    """acclab's vTypes come before the first vehicle (here the file's first element); an
    equipped vehicle changes its type and nothing else; the others are untouched."""
    from simulators.sumo.render import scenario_route_xml

    routed = (
        b'<routes><vehicle id="a" depart="0.00" departLane="1"><route edges="x y"/>'
        b'<stop lane="y_0" duration="5"/></vehicle><vType id="bus" vClass="bus"/>'
        b'<vehicle id="b" type="bus" depart="1.00"><route edges="x y"/></vehicle></routes>'
    )
    root = ET.fromstring(scenario_route_xml(SumoConfig(), routed, {"a": "cacc", "b": "ordinary"}))
    tags = [(el.tag, el.get("id")) for el in root]
    assert tags[:3] == [("vType", "acc"), ("vType", "cacc"), ("vType", "cacc_follower")]
    a, b = root.findall("vehicle")
    assert a.attrib == {"id": "a", "depart": "0.00", "departLane": "1", "type": "cacc"}
    assert a.find("stop") is not None and b.attrib["type"] == "bus"


def test_travel_time_tables_over_all_vehicles_and_per_class(zero: SimulationResult) -> None:
    """route_travel_times on a scenario without an acclab.json: one route group 'all', a row
    per class (equipped class, vClass, vType), each the mean (arrive - depart) of its
    vehicles, recomputed here from the depart details (SUMO's step stamp cancels out)."""
    from pipeline.sql.catalog import connect_tables
    from pipeline.sql.loader import run_metric

    con = connect_tables(zero.runs, events=zero.events)
    rows = {(r["route"], r["class"]): r for r in run_metric(con, "route_travel_times").to_pylist()}
    assert {route for route, _ in rows} == {"all"}
    trips = [t for t in _trips(zero).values() if "arrive_t" in t]
    for cls, members in (
        ("all", trips),
        ("ordinary", trips),
        ("vclass:bus", [t for t in trips if t["vclass"] == "bus"]),
        ("vtype:truck", [t for t in trips if t["vtype_id"] == "truck"]),
    ):
        expected = statistics.mean(float(t["arrive_t"]) - float(t["depart_t"]) for t in members)
        assert rows[("all", cls)]["acc_s"] == pytest.approx(round(expected, 1), abs=0.051), cls
        assert rows[("all", cls)]["vehicles_per_run"] == len(members), cls
