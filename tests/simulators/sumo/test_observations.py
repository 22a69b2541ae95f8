"""The controller view and edge exits of one real 5-minute arterial run, against the
arterial's own parameters, the network file and SUMO's tripinfo output."""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest

from simulators.sumo import SumoConfig, build_scenario
from simulators.sumo.arterial import JUNCTIONS
from simulators.sumo.run import run_one

MAIN_IN = {"J1": "m0", "J2": "m1", "J3": "m2", "J4A": "a3", "J5A": "a4", "J4B": "b3", "J5B": "b4"}


@pytest.fixture(scope="module")
def run(cache_dir: Path, short, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("obs") / "ti.xml"
    config = short(cache_dir, duration_s=300.0, record_every_s=0.0, queue_every_s=0.0)
    events = run_one(config, 0, extra_args=("--tripinfo-output", str(out))).events
    tripinfo = {t.get("id"): t.attrib for t in ET.parse(out).getroot().iter("tripinfo")}
    return {"config": config, "events": events.to_pylist(), "tripinfo": tripinfo}


def _details(detail: str) -> dict[str, str]:
    return dict(p.split("=", 1) for p in detail.split(";"))


def _of(run: dict[str, Any], kind: str) -> list[dict[str, Any]]:
    return [e for e in run["events"] if e["kind"] == kind]


def test_detector_config_covers_every_approach_lane(run: dict[str, Any]) -> None:
    import sumolib

    config: SumoConfig = run["config"]
    scenario = build_scenario(config)
    net = sumolib.net.readNet(str(scenario.net_file))
    rows = {e["source"]: _details(e["detail"]) for e in _of(run, "detector_config")}
    assert all(e["t"] == 0.0 for e in _of(run, "detector_config"))
    lanes = [(sig.tls_id, lane) for sig in scenario.signals for lane, _ in sig.in_lanes]
    assert len(lanes) == 26
    assert set(rows) == {f"{p}_{lane}" for _, lane in lanes for p in ("sb", "adv", "e1")}
    for tls, lane in lanes:
        length_m = net.getLane(lane).getLength()
        main = lane.rsplit("_", 1)[0] == MAIN_IN[tls]
        for prefix, function, distance_m in (
            ("sb", "stop_bar_presence", 0.5),
            ("adv", "advance_count", min(120.0, length_m)),
            ("e1", "stop_bar_count", 0.5),
        ):
            d = rows[f"{prefix}_{lane}"]
            assert (d["device"], d["lane"], d["function"]) == (tls, lane, function)
            assert float(d["distance_m"]) == pytest.approx(distance_m, abs=1e-3)
            assert d["phase"] == ("1" if main else "2")  # main street green first
    # channels 1..n per device, each once
    by_dev: dict[str, list[int]] = defaultdict(list)
    for d in rows.values():
        by_dev[d["device"]].append(int(d["channel"]))
    assert all(sorted(c) == list(range(1, len(c) + 1)) for c in by_dev.values())


def test_phase_durations_equal_the_arterial_program(run: dict[str, Any]) -> None:
    art = run["config"].arterial
    configs = {
        (e["source"], _details(e["detail"])["phase"]): _details(e["detail"])
        for e in _of(run, "phase_config")
    }
    assert {tls for tls, _ in configs} == set(JUNCTIONS) and len(configs) == 14
    seen: dict[tuple[str, str], list[tuple[float, str]]] = defaultdict(list)
    for e in _of(run, "phase"):
        d = _details(e["detail"])
        seen[(e["source"], d["phase"])].append((e["t"], d["state"]))
    assert not _of(run, "phase_end")  # fixed-time programs
    lost_s = art.yellow_s + art.all_red_s
    for i, tls in enumerate(JUNCTIONS):
        main_green = art.main_green_s[i]
        cross_green = art.cycle_s - main_green - 2 * lost_s
        assert (
            configs[(tls, "1")]["lanes"].split(",")
            == [f"{MAIN_IN[tls]}_0", f"{MAIN_IN[tls]}_1"][
                : len(configs[(tls, "1")]["lanes"].split(","))
            ]
        )
        for phase, green_s in (("1", main_green), ("2", cross_green)):
            want = {
                "green": green_s,
                "yellow": art.yellow_s,
                "red_clearance": art.all_red_s,
                "red": art.cycle_s - green_s - lost_s,
            }
            seq = seen[(tls, phase)]
            assert len(seq) >= 12
            states = [s for _, s in seq[1:]]
            cycle = ["green", "yellow", "red_clearance", "red"]
            start = cycle.index(states[0])
            assert states == [cycle[(start + k) % 4] for k in range(len(states))]
            for (t0, state), (t1, _) in itertools.pairwise(seq[1:]):
                assert t1 - t0 == pytest.approx(want[state], abs=1e-6), (tls, phase, state, t0)


def test_detector_on_precedes_off_for_every_vehicle(run: dict[str, Any]) -> None:
    per: dict[tuple[str, int], list[tuple[float, str]]] = defaultdict(list)
    for e in run["events"]:
        if e["kind"] in ("detector_on", "detector_off"):
            per[(e["source"], e["veh_id"])].append((e["t"], e["kind"]))
    assert len(per) > 500
    for key, seq in per.items():
        seq.sort(key=lambda x: (x[0], x[1] == "detector_on"))  # an off before an on at one t
        assert [k for _, k in seq] == ["detector_on", "detector_off"] * (len(seq) // 2), key
        assert len(seq) % 2 == 0


def test_occupancy_of_free_flowing_vehicles(run: dict[str, Any]) -> None:
    """(vehicle length + zone length) / speed, for vehicles passing at constant speed."""
    config: SumoConfig = run["config"]
    ons: dict[tuple[str, int], list[dict[str, Any]]] = defaultdict(list)
    checked = {"sb": 0, "adv": 0}
    for e in run["events"]:
        if e["kind"] == "detector_on":
            ons[(e["source"], e["veh_id"])].append(e)
        elif e["kind"] == "detector_off":
            on = ons[(e["source"], e["veh_id"])].pop(0)
            if abs(on["v"] - e["v"]) > 0.01 or on["v"] < 10.0:
                continue
            prefix = e["source"].split("_", 1)[0]
            zone_m = config.stop_bar_detector_length_m if prefix == "sb" else 0.0
            want_s = (config.length_m + zone_m) / ((on["v"] + e["v"]) / 2)
            assert e["t"] - on["t"] == pytest.approx(want_s, rel=0.01, abs=0.01), (on, e)
            checked[prefix] += 1
    assert checked["sb"] > 30 and checked["adv"] > 100


def test_stop_bar_presence_counts_equal_crossings(run: dict[str, Any]) -> None:
    crossings: dict[str, int] = defaultdict(int)
    for e in _of(run, "detector"):
        crossings[e["source"].removeprefix("e1_")] += 1
    presence: dict[str, int] = defaultdict(int)
    for e in _of(run, "detector_on"):
        if e["source"].startswith("sb_"):
            presence[e["source"].removeprefix("sb_")] += 1
    assert sum(crossings.values()) > 500
    assert presence == crossings


def test_edge_exits_increase_and_end_at_arrival(run: dict[str, Any]) -> None:
    config: SumoConfig = run["config"]
    trips = build_scenario(config).trips
    exits: dict[int, list[tuple[float, str, str]]] = defaultdict(list)
    for e in _of(run, "edge_exit"):
        exits[e["veh_id"]].append((e["t"], e["source"], e["vtype"]))
    classes = {e["veh_id"]: e["vtype"] for e in _of(run, "depart")}
    tripinfo = run["tripinfo"]
    assert len(tripinfo) > 300
    assert sorted(trips[v].veh_id for v in exits) == sorted(tripinfo)
    for v, rows in exits.items():
        times = [t for t, _, _ in rows]  # in event-table order (t, then insertion)
        assert all(b > a for a, b in itertools.pairwise(times)), rows
        assert [e for _, e, _ in rows] == list(trips[v].edges)
        assert {c for _, _, c in rows} == {classes[v]}
        assert times[-1] == pytest.approx(float(tripinfo[trips[v].veh_id]["arrival"]), abs=1e-6)


def test_switched_off_writes_none(cache_dir: Path, short) -> None:
    from simulators.sumo import simulate

    config = short(
        cache_dir, duration_s=30.0, record_every_s=0.0, controller_view=False, edge_exits=False
    )
    kinds = set(simulate(config).events.column("kind").to_pylist())
    new = {"detector_config", "detector_on", "detector_off", "phase_config", "phase"}
    assert kinds & (new | {"phase_end", "edge_exit"}) == set()
    assert {"detector", "signal", "depart"} <= kinds


ACTUATED_J1 = """<additional>
  <tlLogic id="J1" programID="act" type="actuated" offset="0">
    <param key="max-gap" value="3"/>
    <phase duration="20" minDur="10" maxDur="30" state="GGrr"/>
    <phase duration="3" state="yyrr"/>
    <phase duration="2" state="rrrr"/>
    <phase duration="10" minDur="5" maxDur="20" state="rrGG"/>
    <phase duration="3" state="rryy"/>
    <phase duration="2" state="rrrr"/>
  </tlLogic>
</additional>
"""


@pytest.mark.slow
def test_actuated_program_gaps_out_without_demand_and_maxes_out_saturated(
    cache_dir: Path, tmp_path: Path
) -> None:
    """A user scenario (.sumocfg on the arterial's network) whose J1 runs SUMO's actuated
    type: the main street, oversaturated, always reaches its maxDur (max_out); the cross
    street, without any demand, always ends at its minDur (gap_out)."""
    from simulators.sumo import simulate

    net = build_scenario(SumoConfig(cache_dir=cache_dir, duration_s=60.0)).net_file
    (tmp_path / "main.rou.xml").write_text(
        '<routes><flow id="main" from="m0" to="b5" begin="0" end="240" vehsPerHour="3600"/>'
        "</routes>\n"
    )
    (tmp_path / "act.add.xml").write_text(ACTUATED_J1)
    (tmp_path / "act.sumocfg").write_text(
        f'<configuration><input><net-file value="{net}"/>'
        '<route-files value="main.rou.xml"/><additional-files value="act.add.xml"/></input>'
        '<time><begin value="0"/><end value="240"/></time></configuration>\n'
    )
    config = SumoConfig(
        scenario=tmp_path / "act.sumocfg", cache_dir=cache_dir, record_every_s=0.0,
        queue_every_s=0.0, max_time_s=400.0,
    )  # fmt: skip
    events = [e for e in simulate(config).events.to_pylist() if e["source"] == "J1"]
    greens: dict[str, float] = {}
    ends: list[tuple[str, str, float]] = []
    for e in events:
        if e["kind"] not in ("phase", "phase_end"):
            continue
        d = _details(e["detail"])
        if e["kind"] == "phase" and d["state"] == "green":
            greens[d["phase"]] = e["t"]
        elif e["kind"] == "phase_end":
            start = greens[d["phase"]]
            ends.append((d["phase"], d["reason"], round(e["t"] - start, 6), start))
    cross = [(r, g) for p, r, g, _ in ends if p == "2"]
    assert len(cross) >= 4
    assert cross == [("gap_out", 5.0)] * len(cross)
    # saturated from the second main green (the first starts before the first vehicle
    # arrives) until the queue clears after the 240 s of demand
    main = [(r, g) for p, r, g, start in ends if p == "1" and 0.0 < start < 200.0]
    assert len(main) >= 3
    assert main == [("max_out", 30.0)] * len(main)
    # (the state at t = 0 is logged at 0, SUMO's later switches one step after theirs)
    first = [(r, g) for p, r, g, start in ends if p == "1" and start == 0.0]
    assert first == [("gap_out", pytest.approx(10.0, abs=0.1 + 1e-6))]
