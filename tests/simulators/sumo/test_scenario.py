"""Bad scenario input raises ScenarioError; the external North Bethesda scenario runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from simulators.sumo import ScenarioError, SumoConfig, build_scenario, simulate

SHARED = Path(__file__).resolve().parents[4] / "shared" / "data" / "north_bethesda"
needs_shared = pytest.mark.skipif(not SHARED.is_dir(), reason="shared north_bethesda data absent")


def test_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="scenario directory not found"):
        build_scenario(SumoConfig(scenario=tmp_path / "nope", cache_dir=tmp_path))


def test_missing_files(tmp_path: Path) -> None:
    (tmp_path / "x.net.xml").write_text("<net/>")
    with pytest.raises(ScenarioError, match=r"exactly one \*\.flows\.xml"):
        build_scenario(SumoConfig(scenario=tmp_path, cache_dir=tmp_path))


def test_broken_network_file(tmp_path: Path) -> None:
    (tmp_path / "x.net.xml").write_text("<net><edge id='a'")
    (tmp_path / "x.flows.xml").write_text("<flows/>")
    (tmp_path / "x.turn.xml").write_text("<turns/>")
    with pytest.raises(ScenarioError, match="cannot read network") as err:
        build_scenario(SumoConfig(scenario=tmp_path, cache_dir=tmp_path))
    assert "\n" not in str(err.value)


def test_unknown_platoon_edge(cache_dir: Path) -> None:
    config = SumoConfig(
        cache_dir=cache_dir, kind="cacc", share=0.5, platoon_links=("m1", "nosuchedge")
    )
    with pytest.raises(ScenarioError, match="unknown edge in platoon links: nosuchedge"):
        simulate(config)


def test_scenario_error_is_a_value_error() -> None:
    assert issubclass(ScenarioError, ValueError)


def test_arterial_link_sets(cache_dir: Path) -> None:
    s = build_scenario(SumoConfig(cache_dir=cache_dir))
    assert s.platoon_edges("base") == {"m1", "m2"}
    assert s.platoon_edges("extra") == {"m1", "m2", "a3", "b3"}
    assert s.platoon_edges("none") == frozenset()


@needs_shared
def test_north_bethesda_scenario(cache_dir: Path) -> None:
    s = build_scenario(SumoConfig(scenario=SHARED, cache_dir=cache_dir, duration_s=3600.0))
    assert s.name == "north_bethesda"
    assert len(s.trips) == 4094  # jtrrouter on the authors' flows (SOURCE.md)
    assert len(s.signals) == 10
    assert len(s.platoon_edges("extra")) == 15
    routes = {tr.route for tr in s.trips}
    assert {"A", "B", "other"} == routes
    n_a = sum(tr.route == "A" for tr in s.trips)
    n_b = sum(tr.route == "B" for tr in s.trips)
    assert 150 <= n_a <= 300 and 400 <= n_b <= 650  # SOURCE.md: about 220 and 519


@pytest.mark.slow
@needs_shared
def test_north_bethesda_short_run(cache_dir: Path, connect) -> None:
    config = SumoConfig(
        scenario=SHARED,
        cache_dir=cache_dir,
        duration_s=120.0,
        max_time_s=1500.0,
        share=0.5,
        kind="cacc",
        platoon_links="base",
        seed=1,
    )
    r = simulate(config)
    assert r.runs["scenario"].to_pylist() == ["north_bethesda"]
    con = connect(r)
    counts = dict(con.execute("select kind, count(*) from events group by kind").fetchall())
    assert counts["depart"] == counts["arrive"] + counts.get("teleport", 0)
    assert "collision" not in counts
    assert counts.get("platoon_join", 0) > 0
    enabled = set(build_scenario(config).platoon_edges("base"))
    join_edges = {
        e
        for (e,) in con.execute(
            "select regexp_extract(detail, 'edge=([^;]*)', 1) from events "
            "where kind = 'platoon_join'"
        ).fetchall()
    }
    assert {e for e in join_edges if not e.startswith(":")} <= enabled


def test_network_the_tools_reject(tmp_path: Path) -> None:
    """A file sumolib parses but SUMO's tools reject: their first error line, one line."""
    (tmp_path / "x.net.xml").write_text(
        '<net version="1.20"><edge id="a" from="n1" to="n2">'
        '<lane id="a_0" index="0" speed="10" length="100" shape="0,0 100,0"/></edge></net>'
    )
    (tmp_path / "x.flows.xml").write_text(
        '<routes><flow id="f" from="a" begin="0" end="10" number="2"/></routes>'
    )
    (tmp_path / "x.turn.xml").write_text("<turns/>")
    with pytest.raises(ScenarioError, match=r"jtrrouter failed: Error: .*priority") as err:
        simulate(SumoConfig(scenario=tmp_path, cache_dir=tmp_path, duration_s=10.0))
    assert "\n" not in str(err.value)
