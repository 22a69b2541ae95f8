"""The platoon state machine on hand-made states, with a fake libsumo that records calls."""

from __future__ import annotations

from typing import Any

from simulators.sumo.manager import CYAN, GREEN, WHITE, PlatoonManager, VehState


class FakeVehicle:
    def __init__(self) -> None:
        self.types: dict[str, str] = {}
        self.colors: dict[str, tuple[int, ...]] = {}
        self.slowdowns: list[tuple[str, float, float]] = []

    def setType(self, v: str, t: str) -> None:
        self.types[v] = t

    def setColor(self, v: str, c: tuple[int, ...]) -> None:
        self.colors[v] = c

    def slowDown(self, v: str, speed: float, duration: float) -> None:
        self.slowdowns.append((v, speed, duration))


class FakeTraci:
    def __init__(self) -> None:
        self.vehicle = FakeVehicle()


def make() -> tuple[PlatoonManager, FakeTraci, list[tuple[Any, ...]]]:
    traci = FakeTraci()
    events: list[tuple[Any, ...]] = []
    m = PlatoonManager(
        traci,
        frozenset({"m1", "m2"}),
        join_range_m=70.0,
        relay_braking_m_s2=0.5,
        period_s=1.0,
        emit=lambda *e: events.append(e),
    )
    for v in ("c1", "c2", "c3"):
        m.add(v)
    return m, traci, events


def st(
    edge: str,
    leader: str | None,
    gap: float | None,
    a: float = 0.0,
    lane: int = 0,
    nxt: str | None = "m2",
) -> VehState:
    return VehState(edge, f"{edge}_{lane}", leader, gap, 10.0, a, nxt)


def chain(edge: str = "m1") -> dict[str, VehState]:
    return {"c1": st(edge, None, None), "c2": st(edge, "c1", 20.0), "c3": st(edge, "c2", 30.0)}


def kinds(events: list[tuple[Any, ...]]) -> list[tuple[str, str | None]]:
    return [(e[1], e[3]) for e in events]


def test_chain_forms_one_platoon_with_roles_types_and_colors() -> None:
    m, traci, events = make()
    m.tick(1.0, chain())
    assert m.platoons == {1: ["c1", "c2", "c3"]}
    assert m.role == {"c1": "leader", "c2": "follower", "c3": "follower"}
    assert traci.vehicle.types == {"c2": "cacc_follower", "c3": "cacc_follower"}
    assert traci.vehicle.colors == {"c1": CYAN, "c2": WHITE, "c3": WHITE}
    assert kinds(events) == [
        ("platoon_join", "c1"),
        ("platoon_join", "c2"),
        ("platoon_join", "c3"),
    ]
    assert events[1][6] == "role=follower;edge=m1"


def test_no_platoon_off_the_enabled_edges_or_out_of_range() -> None:
    m, _, events = make()
    m.tick(1.0, chain("m0"))
    assert m.platoons == {} and events == []
    far = chain()
    far["c2"] = st("m1", "c1", 75.0)
    far["c3"] = st("m1", "c2", 75.0)
    m.tick(2.0, far)
    assert m.platoons == {} and events == []


def test_lane_change_splits_and_restores_parameters() -> None:
    m, traci, events = make()
    m.tick(1.0, chain())
    events.clear()
    s = chain()
    s["c2"] = st("m1", None, None, lane=1)  # c2 changed lane: no longer behind c1
    s["c3"] = st("m1", "c1", 50.0)  # c3 now directly behind c1: rejoins
    m.tick(2.0, s)
    assert list(m.platoons.values()) == [["c1", "c3"]]  # platoon 1 dissolved, a new one formed
    assert m.role["c2"] == "standalone"
    assert traci.vehicle.types["c2"] == "cacc"  # original (ACC) parameters back
    assert traci.vehicle.colors["c2"] == GREEN
    assert ("platoon_leave", "c2") in kinds(events)


def test_split_in_the_middle_gives_a_new_platoon_behind() -> None:
    m, _, events = make()
    m.add("c4")
    s = chain()
    s["c4"] = st("m1", "c3", 10.0)
    m.tick(1.0, s)
    assert m.platoons == {1: ["c1", "c2", "c3", "c4"]}
    events.clear()
    s["c3"] = st("m1", "x9", 10.0)  # an ordinary vehicle cut in between c2 and c3
    m.tick(2.0, s)
    assert m.platoons == {1: ["c1", "c2"], 2: ["c3", "c4"]}
    assert kinds(events) == [("platoon_split", "c3")]
    assert events[0][6] == "new=2;size=2"


def test_route_divergence_splits() -> None:
    m, _, events = make()
    m.tick(1.0, chain())
    s = chain()
    s["c3"] = st("m1", "c2", 30.0, nxt="other")
    events.clear()
    m.tick(2.0, s)
    assert m.platoons == {1: ["c1", "c2"]}
    assert kinds(events) == [("platoon_leave", "c3")]


def test_leader_leaving_the_edges_hands_over() -> None:
    m, traci, events = make()
    m.tick(1.0, chain())
    events.clear()
    s = chain()
    s["c1"] = st("a3", None, None)
    m.tick(2.0, s)
    assert m.platoons == {1: ["c2", "c3"]}
    assert kinds(events) == [("platoon_leave", "c1"), ("platoon_leader_change", "c2")]
    assert traci.vehicle.types["c2"] == "cacc"
    assert traci.vehicle.colors["c2"] == CYAN
    assert m.role["c1"] == "standalone"


def test_arrival_removes_and_dissolves() -> None:
    m, _, events = make()
    s = {"c1": st("m1", None, None), "c2": st("m1", "c1", 20.0)}
    m.tick(1.0, s)
    events.clear()
    m.remove(2.0, "c1", "arrived")
    assert m.platoons == {}
    assert m.role == {"c2": "standalone", "c3": "standalone"}
    assert kinds(events) == [("platoon_leave", "c1"), ("platoon_leave", "c2")]


def test_platoons_merge_front_keeps_its_id() -> None:
    m, _, _ = make()
    m.add("c4")
    s = {
        "c1": st("m1", None, None),
        "c2": st("m1", "c1", 20.0),
        "c3": st("m1", "x9", 90.0),
        "c4": st("m1", "c3", 20.0),
    }
    m.tick(1.0, s)
    assert m.platoons == {1: ["c1", "c2"], 2: ["c3", "c4"]}
    s["c3"] = st("m1", "c2", 40.0)
    m.tick(2.0, s)
    assert m.platoons == {1: ["c1", "c2", "c3", "c4"]}


def test_leader_braking_is_relayed() -> None:
    m, traci, _ = make()
    s = chain()
    s["c1"] = st("m1", None, None, a=-1.5)
    m.tick(1.0, s)
    assert traci.vehicle.slowdowns == [("c2", 8.5, 1.0), ("c3", 8.5, 1.0)]
    traci.vehicle.slowdowns.clear()
    s["c1"] = st("m1", None, None, a=-0.3)
    m.tick(2.0, s)
    assert traci.vehicle.slowdowns == []
    s["c1"] = st("m1", None, None, a=-6.0)  # emergency braking: relayed as at most decel 2
    m.tick(3.0, s)
    assert traci.vehicle.slowdowns == [("c2", 8.0, 1.0), ("c3", 8.0, 1.0)]


def five() -> tuple[PlatoonManager, FakeTraci, list[tuple[Any, ...]], dict[str, VehState]]:
    """c1..c5 in one platoon on m1 (c1 leads)."""
    m, traci, events = make()
    for v in ("c4", "c5"):
        m.add(v)
    s = chain()
    s["c4"] = st("m1", "c3", 25.0)
    s["c5"] = st("m1", "c4", 25.0)
    m.tick(1.0, s)
    assert m.platoons == {1: ["c1", "c2", "c3", "c4", "c5"]}
    events.clear()
    return m, traci, events, s


def test_teleported_follower_gets_its_vtype_back_and_is_managed_again() -> None:
    m, traci, events, s = five()
    m.remove(2.0, "c2", "teleport")
    # at once, before any tick: c2 drives with its own vType again, no longer managed
    assert traci.vehicle.types["c2"] == "cacc"
    assert traci.vehicle.colors["c2"] == GREEN
    assert "c2" not in m.role and "c2" not in m.member_of
    # c1 is left alone in front; c3..c5 stay a platoon (the first piece of size >= 2 keeps 1)
    assert m.platoons == {1: ["c3", "c4", "c5"]}
    assert kinds(events) == [
        ("platoon_leave", "c2"),
        ("platoon_leave", "c1"),
        ("platoon_leader_change", "c3"),
    ]
    assert events[0][6] == "reason=teleport"
    m.apply()
    assert traci.vehicle.types["c3"] == "cacc" and traci.vehicle.colors["c3"] == CYAN
    assert traci.vehicle.colors["c1"] == GREEN
    # while teleporting it is not in the states and cannot join; it reappears behind c5
    del s["c2"]
    s["c3"] = st("m1", None, None)
    m.tick(3.0, s)
    assert m.platoons == {1: ["c3", "c4", "c5"]}
    m.add("c2")
    s["c2"] = st("m1", "c5", 30.0)
    events.clear()
    m.tick(4.0, s)
    assert m.platoons == {1: ["c3", "c4", "c5", "c2"]}
    assert kinds(events) == [("platoon_join", "c2")]
    assert traci.vehicle.types["c2"] == "cacc_follower"


def test_teleported_leader_keeps_cacc_and_arrival_touches_nothing() -> None:
    m, traci, _, _ = five()
    calls = dict(traci.vehicle.types)
    m.remove(2.0, "c1", "teleport")
    assert "c1" not in traci.vehicle.types  # a leader already has vType cacc
    assert traci.vehicle.colors["c1"] == GREEN
    assert m.platoons == {1: ["c2", "c3", "c4", "c5"]}
    m.remove(2.0, "c5", "arrived")  # an arrived vehicle is gone: no call for it
    assert traci.vehicle.types == calls and traci.vehicle.colors["c5"] == WHITE
    assert m.platoons == {1: ["c2", "c3", "c4"]}


def test_removing_a_middle_member_splits_the_platoon_there() -> None:
    m, traci, events, _ = five()
    m.remove(2.0, "c3", "arrived")
    assert m.platoons == {1: ["c1", "c2"], 2: ["c4", "c5"]}  # contiguous, no gap inside 1
    assert m.role == {
        "c1": "leader",
        "c2": "follower",
        "c4": "leader",
        "c5": "follower",
    }
    assert kinds(events) == [("platoon_leave", "c3"), ("platoon_split", "c4")]
    assert events[1][2] == "1" and events[1][6] == "new=2;size=2"
    m.apply()
    assert traci.vehicle.types["c4"] == "cacc" and traci.vehicle.colors["c4"] == CYAN
    assert traci.vehicle.types["c5"] == "cacc_follower"


def test_merge_events_carry_each_members_own_speed_and_gap() -> None:
    m, _, events = make()
    m.add("c4")
    s = {
        "c1": VehState("m1", "m1_0", None, None, 12.0, 0.0, "m2"),
        "c2": VehState("m1", "m1_0", "c1", 20.0, 11.0, 0.0, "m2"),
        "c3": VehState("m1", "m1_0", "x9", 90.0, 9.0, 0.0, "m2"),
        "c4": VehState("m1", "m1_0", "c3", 15.0, 8.5, 0.0, "m2"),
    }
    m.tick(1.0, s)
    events.clear()
    s["c3"] = VehState("m1", "m1_0", "c2", 40.0, 9.5, 0.0, "m2")
    m.tick(2.0, s)
    assert m.platoons == {1: ["c1", "c2", "c3", "c4"]}
    joins = [(e[3], e[4], e[5], e[6]) for e in events if e[1] == "platoon_join"]
    assert joins == [
        ("c3", 9.5, 40.0, "role=follower;edge=m1;merge_from=2"),
        ("c4", 8.5, 15.0, "role=follower;edge=m1;merge_from=2"),
    ]
