"""The North Bethesda repair does what repair.py claims, and nothing else, on the real network.

Expectations are read from the networks with sumolib (independent of repair.py's own XML
handling): the Towne Rd approach ``-50846720#0`` has one shared lane before the repair and a
through lane plus a left pocket after it; ``-50846713#1`` has one straight lane before and
two after (into a two-lane sink ``-5974128``); lane 2 of ``243728742#0`` gets a feed from
the main approach; signal programs, link indices, edge-to-edge
connections and edge lengths are the authors'. Skipped when the shared data is absent.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from simulators.sumo import ScenarioError
from simulators.sumo.arterial import build_network
from simulators.sumo.config import ArterialConfig
from simulators.sumo.repair import repair_network

SHARED = Path(__file__).resolve().parents[4] / "shared" / "data" / "north_bethesda"
needs_shared = pytest.mark.skipif(not SHARED.is_dir(), reason="shared north_bethesda data absent")

POCKET = "-50846720#0"
TLS = "49228579"
SINK = "-5974128"
PKWY = "-50846713#1"
PKWY_TLS = "cluster_648538736_648538737"


def _read(path: Path):
    import sumolib

    return sumolib.net.readNet(str(path), withPrograms=True)


def _tl_links(net) -> dict[tuple[str, str], tuple[str, int]]:
    return {
        (i.getID(), o.getID()): (tls.getID(), idx)
        for tls in net.getTrafficLights()
        for i, o, idx in tls.getConnections()
    }


@pytest.fixture(scope="module")
def nets(tmp_path_factory: pytest.TempPathFactory):
    if not SHARED.is_dir():
        pytest.skip("shared north_bethesda data absent")
    repaired = repair_network(SHARED, tmp_path_factory.mktemp("repair-cache"))
    return _read(SHARED / "moco.net.xml"), _read(repaired.net_file), repaired


@needs_shared
def test_pocket_exists_after_repair_and_not_before(nets) -> None:
    before, after, _ = nets
    links_before = _tl_links(before)
    links_after = _tl_links(after)
    # Before: one lane shared by the through link 12 and the left link 13.
    assert before.getEdge(POCKET).getLaneNumber() == 1
    assert links_before[(f"{POCKET}_0", "-143009954_1")] == (TLS, 12)
    assert links_before[(f"{POCKET}_0", "-142530979_1")] == (TLS, 13)
    assert (f"{POCKET}_1", "-142530979_1") not in links_before
    # After: lane 0 through (link 12), lane 1 left (link 13), same signal links.
    assert after.getEdge(POCKET).getLaneNumber() == 2
    assert links_after[(f"{POCKET}_0", "-143009954_1")] == (TLS, 12)
    assert links_after[(f"{POCKET}_1", "-142530979_1")] == (TLS, 13)
    assert (f"{POCKET}_0", "-142530979_1") not in links_after
    assert (f"{POCKET}_1", "-143009954_1") not in links_after
    feeder = after.getLane("-50846720#1.35_2")
    assert sorted(c.getToLane().getID() for c in feeder.getOutgoing()) == [
        f"{POCKET}_0",
        f"{POCKET}_1",
    ]
    feeder_before = before.getLane("-50846720#1.35_2")
    assert [c.getToLane().getID() for c in feeder_before.getOutgoing()] == [f"{POCKET}_0"]


@needs_shared
def test_second_through_lane_after_repair_and_not_before(nets) -> None:
    before, after, _ = nets
    lb, la = _tl_links(before), _tl_links(after)
    # Before: only lane 0 of -50846713#1 goes straight (link 1), into the one-lane sink.
    assert before.getEdge(SINK).getLaneNumber() == 1
    assert lb[(f"{PKWY}_0", f"{SINK}_0")] == (PKWY_TLS, 1)
    assert [(k, v) for k, v in lb.items() if k[0] == f"{PKWY}_1"] == [
        ((f"{PKWY}_1", "50846755#3_0"), (PKWY_TLS, 2))
    ]
    # After: lane 1 also goes straight, into the new sink lane 1, on the same signal link 1.
    assert after.getEdge(SINK).getLaneNumber() == 2
    assert la[(f"{PKWY}_0", f"{SINK}_0")] == (PKWY_TLS, 1)
    assert la[(f"{PKWY}_1", f"{SINK}_1")] == (PKWY_TLS, 1)
    assert la[(f"{PKWY}_1", "50846755#3_0")] == (PKWY_TLS, 2)
    assert after.getEdge(SINK).getOutgoing() == {}  # still a sink


@needs_shared
def test_new_lane_fed_after_repair_and_not_before(nets) -> None:
    before, after, _ = nets

    def into(net, lane: str) -> list[str]:
        return sorted(
            c.getFromLane().getID()
            for e in net.getEdges()
            for ln in e.getLanes()
            for c in ln.getOutgoing()
            if c.getToLane().getID() == lane
        )

    # Lane 2 of 243728742#0 (the way to the left-turn lane 243728742#0.50_4) is fed only by
    # the minor left turn of 243728741#4 before, and by the main approach 244626184#2 after.
    assert into(before, "243728742#0_2") == ["243728741#4_1"]
    assert into(after, "243728742#0_2") == ["243728741#4_1", "244626184#2_1"]
    assert into(after, "243728742#0_1") == into(before, "243728742#0_1")


@needs_shared
def test_everything_else_is_the_authors(nets) -> None:
    before, after, _ = nets
    # Same edges, lane counts (but the two widened), speeds, lengths within 0.2 m.
    assert {e.getID() for e in before.getEdges()} == {e.getID() for e in after.getEdges()}
    for e in before.getEdges():
        other = after.getEdge(e.getID())
        if e.getID() not in (POCKET, SINK):
            assert other.getLaneNumber() == e.getLaneNumber(), e.getID()
        # The widened sink's lanes start 3 m later at the authors' junction shape.
        tolerance_m = 3.5 if e.getID() == SINK else 0.2
        assert abs(other.getLength() - e.getLength()) < tolerance_m, e.getID()
        assert other.getSpeed() == pytest.approx(e.getSpeed()), e.getID()

    # Same edge-to-edge connections: routes built on the authors' net are valid here.
    def edge_pairs(net) -> set[tuple[str, str]]:
        return {(e.getID(), o.getID()) for e in net.getEdges() for o in e.getOutgoing()}

    assert edge_pairs(before) == edge_pairs(after)
    # Same signal programs, phase by phase.
    for tls in before.getTrafficLights():
        old = [(p.duration, p.state) for p in next(iter(tls.getPrograms().values())).getPhases()]
        new_tls = after.getTLS(tls.getID())
        new = [
            (p.duration, p.state) for p in next(iter(new_tls.getPrograms().values())).getPhases()
        ]
        assert new == old, tls.getID()
    # Same signal link of every lane-to-lane connection except the moved and added ones.
    moved = {
        (f"{POCKET}_0", "-142530979_1"),
        (f"{POCKET}_1", "-142530979_1"),
        (f"{PKWY}_1", f"{SINK}_1"),
    }
    lb, la = _tl_links(before), _tl_links(after)
    assert {k: v for k, v in lb.items() if k not in moved} == {
        k: v for k, v in la.items() if k not in moved
    }


@needs_shared
def test_deterministic_and_cached(nets, tmp_path: Path) -> None:
    _, _, first = nets
    again = repair_network(SHARED, tmp_path)
    assert again.net_file.name == first.net_file.name
    assert again.net_file.read_bytes() == first.net_file.read_bytes()
    mtime = again.net_file.stat().st_mtime_ns
    assert repair_network(SHARED, tmp_path).net_file.stat().st_mtime_ns == mtime  # reused
    assert again.sumo_options == () and again.jtrrouter_options == ()
    assert again.fixes == (
        "towne_rd_left_pocket",
        "pkwy_towne_second_through",
        "ejefferson_sb_lane_feed",
    )
    assert b"generated on" not in again.net_file.read_bytes()[:2000]  # no date in the header


def test_other_network_is_refused(tmp_path: Path) -> None:
    net = build_network(ArterialConfig(), tmp_path / "cache")
    scen = tmp_path / "arterial"
    scen.mkdir()
    (scen / "arterial.net.xml").write_bytes(net.read_bytes())
    with pytest.raises(ScenarioError, match="repair towne_rd_left_pocket does not apply") as err:
        repair_network(scen, tmp_path / "cache")
    assert "\n" not in str(err.value)


def test_missing_network(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"exactly one \*\.net\.xml"):
        repair_network(tmp_path, tmp_path / "cache")


@needs_shared
def test_repaired_scenario_runs_the_authors_routes(tmp_path: Path) -> None:
    """Both variants get jtrrouter's routes on the authors' network: the same trips, by
    departure, route label and edge list; the repaired one is named apart."""
    from simulators.sumo.build import build_scenario
    from simulators.sumo.config import SumoConfig

    common = dict(scenario=SHARED, cache_dir=tmp_path, duration_s=600.0, seed=2)
    authors = build_scenario(SumoConfig(**common))
    repaired = build_scenario(SumoConfig(network="repaired", **common))
    assert authors.name == "north_bethesda"
    assert repaired.name == "north_bethesda-repaired"
    assert repaired.net_file != authors.net_file
    assert len(authors.trips) > 500
    assert repaired.trips == authors.trips
