"""The controller view's pure functions on hand-made programs, state sequences and outputs."""

from __future__ import annotations

from pathlib import Path

import pytest

from simulators.sumo import controller as ctl
from simulators.sumo.controller import ProgramPhase, SignalChange

ARTERIAL = ["GGrr", "yyrr", "rrrr", "rrGG", "rryy", "rrrr"]


def test_signal_groups_of_a_two_phase_program() -> None:
    lanes = [["m1_0"], ["m1_1"], ["n_0"], ["s_0"]]
    groups = ctl.signal_groups(ARTERIAL, lanes)
    assert [(g.number, g.links, g.lanes) for g in groups] == [
        (1, (0, 1), ("m1_0", "m1_1")),
        (2, (2, 3), ("n_0", "s_0")),
    ]
    assert ctl.phase_config_detail(groups[1]) == "phase=2;links=2,3;lanes=n_0,s_0"


def test_signal_groups_split_on_any_difference_and_skip_constant_links() -> None:
    # link 0/1: through, same everywhere; link 2: a protected-then-permitted left (G then g,
    # red in the cross phase) differs from 0/1 in phase 1 only; link 3 always red; link 4
    # always green (a free right turn); links 5/6: the cross street, green first in phase 3.
    program = ["rrGrGrr", "GGgrGrr", "yyyrGrr", "rrrrGGG", "rrrrGyy"]
    groups = ctl.signal_groups(program, [[f"l{i}"] for i in range(7)])
    # numbered by first green: link 2 (phase 0), links 0/1 (phase 1), links 5/6 (phase 3)
    assert [g.links for g in groups] == [(2,), (0, 1), (5, 6)]
    assert [g.number for g in groups] == [1, 2, 3]
    # a lane feeding two groups belongs to the one with most of its links
    lanes = [["a"], ["a"], ["a"], [], [], ["b"], ["b"]]
    assert ctl.lane_phase("a", groups, lanes) == 2
    assert ctl.lane_phase("b", groups, lanes) == 3
    assert ctl.lane_phase("nowhere", groups, lanes) == 0


def _fixed_changes(cycle0: float = 0.0) -> list[SignalChange]:
    # the arterial's program: 34 green, 3 yellow, 2 all-red, 46 cross green, 3, 2 (90 s)
    times = [0.0, 34.0, 37.0, 39.0, 85.0, 88.0, 90.0, 124.0]
    return [SignalChange(cycle0 + t, i % 6, ARTERIAL[i % 6]) for i, t in enumerate(times)]


def test_phase_events_of_a_fixed_time_cycle() -> None:
    groups = ctl.signal_groups(ARTERIAL, [])
    got = [(e.t, e.kind, e.phase, e.value) for e in ctl.phase_events(_fixed_changes(), groups)]
    assert got == [
        (0.0, "phase", 2, "red"),  # start: everything in its current state, reds first
        (0.0, "phase", 1, "green"),
        (34.0, "phase", 1, "yellow"),
        (37.0, "phase", 1, "red_clearance"),
        (39.0, "phase", 1, "red"),  # end of red clearance when the cross street turns green
        (39.0, "phase", 2, "green"),
        (85.0, "phase", 2, "yellow"),
        (88.0, "phase", 2, "red_clearance"),
        (90.0, "phase", 2, "red"),
        (90.0, "phase", 1, "green"),
        (124.0, "phase", 1, "yellow"),
    ]
    assert ctl.phase_events(_fixed_changes(), groups)[-1].detail() == "phase=1;state=yellow"


def test_green_to_red_without_yellow_and_zero_all_red() -> None:
    program = ["Gr", "yr", "rG", "rr"]
    groups = ctl.signal_groups(program, [])
    changes = [
        SignalChange(0.0, 0, "Gr"),
        SignalChange(10.0, 1, "yr"),
        SignalChange(13.0, 2, "rG"),  # yellow straight into the other green: 0 s clearance
        SignalChange(30.0, 3, "rr"),  # green straight to red: no clearance
        SignalChange(32.0, 0, "Gr"),
    ]
    got = [(e.t, e.phase, e.value) for e in ctl.phase_events(changes, groups)]
    assert got == [
        (0.0, 2, "red"),
        (0.0, 1, "green"),
        (10.0, 1, "yellow"),
        (13.0, 1, "red_clearance"),
        (13.0, 1, "red"),
        (13.0, 2, "green"),
        (30.0, 2, "red"),
        (32.0, 1, "green"),
    ]


def test_phase_end_gap_out_and_max_out() -> None:
    program = [
        ProgramPhase("Gr", 10.0, 5.0, 20.0),  # actuated main green
        ProgramPhase("yr", 3.0, 3.0, 3.0),
        ProgramPhase("rG", 15.0, 15.0, 15.0),  # fixed cross green
        ProgramPhase("ry", 3.0, 3.0, 3.0),
    ]
    groups = ctl.signal_groups([p.state for p in program], [])
    seq = [(0.0, 0), (20.0, 1), (23.0, 2), (38.0, 3), (41.0, 0), (48.3, 1), (51.3, 2), (66.3, 3)]
    changes = [SignalChange(t, i, program[i].state) for t, i in seq]
    events = ctl.phase_events(changes, groups, program, actuated=True, half_step_s=0.05)
    ends = [(e.t, e.phase, e.value) for e in events if e.kind == "phase_end"]
    # 20 s = maxDur: max out; 7.3 s < 20: gap out; the fixed cross green: no reason
    assert ends == [(20.0, 1, "max_out"), (48.3, 1, "gap_out")]
    # Indiana order: the phase end precedes the yellow at the same time
    at_20 = [(e.kind, e.value) for e in events if e.t == 20.0]
    assert at_20 == [("phase_end", "max_out"), ("phase", "yellow")]
    # the same sequence in a fixed-time program: no phase_end
    assert all(
        e.kind == "phase" for e in ctl.phase_events(changes, groups, program, actuated=False)
    )


def test_detector_specs_positions_and_channels(tmp_path: Path) -> None:
    specs = ctl.detector_specs(
        [("J1", [("m0_0", 400.0), ("short_0", 50.0), ("tiny_0", 8.0)])],
        advance_setback_m=120.0,
        stop_bar_length_m=12.0,
        stop_bar_setback_m=0.5,
    )
    by_id = {d.det_id: d for d in specs}
    assert by_id["sb_m0_0"].loops == (("sb_m0_0_up", 387.5), ("e1_m0_0", 399.5))
    assert by_id["sb_m0_0"].distance_m == 0.5
    assert by_id["adv_m0_0"].loops == (("adv_m0_0", 280.0),) * 2
    assert by_id["adv_m0_0"].distance_m == 120.0
    # a lane shorter than the setback: the loop at its start, the true distance reported
    assert by_id["adv_short_0"].loops[0][1] == 0.0 and by_id["adv_short_0"].distance_m == 50.0
    # a lane shorter than the zone: the zone starts at the lane's start
    assert by_id["sb_tiny_0"].loops == (("sb_tiny_0_up", 0.0), ("e1_tiny_0", 7.5))
    assert by_id["e1_m0_0"].loops == () and by_id["e1_m0_0"].function == "stop_bar_count"
    chans = ctl.channels(specs)
    assert [chans[f"sb_{x}"] for x in ("m0_0", "short_0", "tiny_0")] == [1, 2, 3]
    assert [chans[f"adv_{x}"] for x in ("m0_0", "short_0", "tiny_0")] == [4, 5, 6]
    assert chans["e1_tiny_0"] == 9
    assert ctl.detector_config_detail(by_id["adv_short_0"], 5, 2) == (
        "device=J1;channel=5;phase=2;function=advance_count;lane=short_0;distance_m=50"
    )
    xml = ctl.detector_xml(specs, tmp_path / "o.xml")
    # 1 per zone (its downstream end is the count loop, which the run builds) + 1 per advance
    assert xml.count("<instantInductionLoop ") == 6 and 'id="e1_' not in xml


LOOPS_XML = """<instantE1>
  <instantOut id="sb_a_up" time="10.00" state="enter" vehID="v1" speed="10.00" length="5"/>
  <instantOut id="sb_a_up" time="10.50" state="leave" vehID="v1" speed="10.00" length="5"/>
  <instantOut id="sb_a_up" time="11.00" state="enter" vehID="v2" speed="9.00" length="5"/>
  <instantOut id="e1_a" time="11.70" state="enter" vehID="v1" speed="10.00" length="5"/>
  <instantOut id="e1_a" time="11.90" state="stay" vehID="v1" speed="10.00" length="5"/>
  <instantOut id="e1_a" time="12.20" state="leave" vehID="v1" speed="10.00" length="5"/>
  <instantOut id="e1_a" time="12.50" state="enter" vehID="v3" speed="8.50" length="5"/>
  <instantOut id="e1_a" time="13.00" state="leave" vehID="v3" speed="8.00" length="5"/>
  <instantOut id="adv_a" time="5.00" state="enter" vehID="v1" speed="13.00" length="5"/>
  <instantOut id="adv_a" time="5.40" state="leave" vehID="v1" speed="12.00" length="5"/>
</instantE1>
"""


def test_instant_loop_output_paired_into_actuations(tmp_path: Path) -> None:
    out = tmp_path / "loops.xml"
    out.write_text(LOOPS_XML)
    passes = ctl.parse_instant_loops(out)
    assert len(passes) == 9  # the stay line is dropped
    specs = ctl.detector_specs([("J", [("a", 200.0)])], 120.0, 12.0, 0.5)
    got = [
        (a.det_id, a.veh, a.on_t, a.on_speed_m_s, a.off_t, a.off_speed_m_s)
        for a in ctl.actuations(passes, specs)
    ]
    # v2 never leaves the zone's far end (changed lanes / run ended): not reported; v3
    # changed lanes into the zone: on when its front reached the far end
    assert got == [
        ("adv_a", "v1", 5.0, 13.0, 5.4, 12.0),
        ("sb_a", "v1", 10.0, 10.0, 12.2, 10.0),
        ("sb_a", "v3", 12.5, 8.5, 13.0, 8.0),
    ]


VEHROUTE_XML = """<routes>
    <vehicle id="a" depart="1.30" arrival="62.50">
        <route edges="e1 e2" exitTimes="40.10 62.50"/>
    </vehicle>
    <vehicle id="b" depart="2.00" arrival="80.00">
        <routeDistribution>
            <route replacedOnEdge="e1" replacedAtTime="5.00" edges="e1 e9"/>
            <route edges="e1 e3 e4" exitTimes="20.00 50.00 80.00"/>
        </routeDistribution>
    </vehicle>
</routes>
"""


def test_parse_vehroute_exit_times(tmp_path: Path) -> None:
    out = tmp_path / "vr.xml"
    out.write_text(VEHROUTE_XML)
    got = [(e.veh, e.edge, e.t) for e in ctl.parse_vehroute(out)]
    assert got == [
        ("a", "e1", 40.1),
        ("a", "e2", 62.5),
        ("b", "e1", 20.0),
        ("b", "e3", 50.0),
        ("b", "e4", 80.0),
    ]


@pytest.mark.parametrize(
    ("raw", "enc"), [("m1_0", "m1_0"), ("a;b=c", "a%3Bb%3Dc"), ("1,2%", "1%2C2%25")]
)
def test_encode(raw: str, enc: str) -> None:
    assert ctl.encode(raw) == enc
