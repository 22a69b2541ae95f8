"""The authors' actuation table as SUMO actuated programs (simulators/sumo/actuated.py).

Expectations are the table's numbers read by hand from ``actuated_signals_cfg.xml`` and the
phase changes SUMO reports in a real run (signal events), not the module's own output."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import pytest

from simulators.sumo import ScenarioError
from simulators.sumo.actuated import Intersection, Loop, Phase, read_table, render
from simulators.sumo.config import SumoConfig

SHARED = Path(__file__).resolve().parents[4] / "shared" / "data" / "north_bethesda"
needs_shared = pytest.mark.skipif(not SHARED.is_dir(), reason="shared north_bethesda data absent")
FARM_HAVEN = "cluster_290051904_49145925"
STEP_S = 0.5  # the actuated run's step


@needs_shared
def test_read_table_of_the_authors() -> None:
    table = read_table(SHARED / "actuated_signals_cfg.xml")
    assert len(table) == 7
    first = table[0]
    assert first.tls_id == FARM_HAVEN
    assert (first.offset_s, first.cycle_s, first.extension_s, first.gap_s) == (98, 120, 3, 3)
    assert [p.duration_s for p in first.phases][:3] == [50, 3, 20]
    assert (first.phases[0].min_green_s, first.phases[0].max_green_s) == (35, 50)
    assert len(first.phases[0].loops) == 8
    assert first.phases[0].loops[0] == Loop("EAA7", "116069075#0.376_3", 26.0)
    assert table[2].extension_s == 6  # Montrose Rd & Montrose Pkwy


def test_render_reads_the_table_as_documented() -> None:
    loop = Loop("D1", "a_0", 20.0)
    table = (
        Intersection(
            "J",
            offset_s=7,
            cycle_s=60,
            extension_s=5,
            gap_s=3,
            phases=(
                Phase(30, "Gr", 10, 30, (loop,)),  # actuated
                Phase(4, "yr", 4, 4, ()),
                Phase(20, "rG", 10, 20, ()),  # no detector: runs its duration
            ),
        ),
    )
    lanes = {"J": {"a_0": "act_D1"}}
    text = render(table, lanes, "extension")
    assert 'id="act_D1" lane="a_0" pos="20"' in text
    assert 'type="actuated" offset="7"' in text
    assert '<param key="max-gap" value="5"/>' in text
    assert '<param key="a_0" value="act_D1"/>' in text
    phases = re.findall(r'duration="(\S+)" minDur="(\S+)" maxDur="(\S+)" state="(\w+)"', text)
    assert phases == [("30", "10", "30", "Gr"), ("4", "4", "4", "yr"), ("20", "20", "20", "rG")]
    assert '<param key="max-gap" value="3"/>' in render(table, lanes, "gap")


def test_malformed_tables(tmp_path: Path) -> None:
    bad = tmp_path / "t.xml"
    bad.write_text("<configuration><intersection id='J'>")
    with pytest.raises(ScenarioError, match="cannot read"):
        read_table(bad)
    bad.write_text(
        "<configuration><intersection id='J' offset='0' cycletime='60' extension='3' gap='3'>"
        "<phase duration='10' state='Gr' min_green='12' max_green='10'/></intersection>"
        "</configuration>"
    )
    with pytest.raises(ScenarioError, match="min_green"):
        read_table(bad)
    bad.write_text("<configuration/>")
    with pytest.raises(ScenarioError, match="no intersections"):
        read_table(bad)


def test_actuated_needs_a_scenario_directory() -> None:
    with pytest.raises(ValueError, match="actuated"):
        SumoConfig(signals="actuated")


@needs_shared
def test_state_length_is_checked_against_the_network(tmp_path: Path) -> None:
    from simulators.sumo.actuated import actuated_additional

    scenario = tmp_path / "nb"
    scenario.mkdir()
    text = (SHARED / "actuated_signals_cfg.xml").read_text()
    (scenario / "actuated_signals_cfg.xml").write_text(
        text.replace('state="grrGGGGggrrGGGGg"', 'state="grrGGGGggrrGGGG"', 1)
    )
    with pytest.raises(ScenarioError, match="signal states"):
        actuated_additional(scenario, SHARED / "moco.net.xml", tmp_path / "cache")


@needs_shared
def test_table_is_an_input_of_the_identity(tmp_path: Path) -> None:

    table = (SHARED / "actuated_signals_cfg.xml").resolve()
    actuated = SumoConfig(scenario=SHARED, signals="actuated", cache_dir=tmp_path)
    assert table in actuated.input_files()
    assert table not in SumoConfig(scenario=SHARED, cache_dir=tmp_path).input_files()


def _phase_durations(events, tls: str) -> list[tuple[int, float]]:
    rows = sorted(
        (t, int(re.search(r"phase=(\d+)", d).group(1)))
        for t, k, s, d in zip(
            events["t"].to_pylist(),
            events["kind"].to_pylist(),
            events["source"].to_pylist(),
            events["detail"].to_pylist(),
            strict=True,
        )
        if k == "signal" and s == tls
    )
    return [(p, t1 - t0) for (t0, p), (t1, _) in itertools.pairwise(rows)]


@pytest.mark.slow
@needs_shared
def test_actuated_phases_stay_within_the_table(tmp_path: Path) -> None:
    """A real 900 s run: at every actuated signal the phases follow each other in order, and
    each lasts between the table's min_green and max_green (its duration when it has no
    detectors); some phases end strictly between them (extended, then gapped out), which a
    fixed program never does. Farm Haven's fixed program repeats its phase 0 unchanged.
    Steps of 0.5 s (the study's are 0.1 s): a phase change is seen at the step after it, so
    durations are within one step of the table's bounds; the network costs five times less."""
    from simulators.sumo import simulate

    base = dict(
        scenario=SHARED,
        cache_dir=tmp_path,
        duration_s=900.0,
        max_time_s=900.0,
        record_every_s=0.0,
        queue_every_s=0.0,
        controller_view=False,  # the test reads the signal events only
        edge_exits=False,
        seed=1,
        step_length_s=STEP_S,
    )
    # three fixed cycles are enough to see phase 0 repeat
    short = dict(base, duration_s=450.0, max_time_s=450.0)
    fixed = _phase_durations(simulate(SumoConfig(**short)).events, FARM_HAVEN)
    main_fixed = [d for p, d in fixed[1:] if p == 0]
    assert main_fixed and max(main_fixed) - min(main_fixed) < STEP_S + 0.05
    events = simulate(SumoConfig(signals="actuated", **base)).events
    between = 0
    for inter in read_table(SHARED / "actuated_signals_cfg.xml"):
        durations = _phase_durations(events, inter.tls_id)[1:]  # the first may be partial
        assert len(durations) >= 3 * len(inter.phases)
        phases = [p for p, _ in durations]
        assert all(b == (a + 1) % len(inter.phases) for a, b in itertools.pairwise(phases))
        for p, d in durations:
            ph = inter.phases[p]
            lo, hi = (ph.min_green_s, ph.max_green_s) if ph.loops else (ph.duration_s,) * 2
            assert lo - STEP_S - 0.05 <= d <= hi + STEP_S + 0.05, (inter.tls_id, p, d)
            between += lo + 2 * STEP_S < d < hi - 2 * STEP_S
    assert between >= 10
