from pathlib import Path

import pytest
from pydantic import ValidationError

from simulators.sumo import ArterialConfig, SumoConfig


def test_defaults_follow_the_paper() -> None:
    c = SumoConfig()
    assert (c.ordinary.tau_s, c.ordinary.min_gap_m) == (2.05, 4.0)
    assert (c.acc.tau_s, c.acc.min_gap_m) == (1.1, 3.0)
    assert (c.follower.tau_s, c.follower.min_gap_m) == (0.8, 3.0)
    assert (c.accel_m_s2, c.decel_m_s2, c.step_length_s) == (1.5, 2.0, 0.1)
    assert c.join_range_m == 70.0
    assert c.scenario_name == "arterial"


def test_cache_dir_does_not_change_the_digest() -> None:
    a = SumoConfig(cache_dir=Path("/tmp/a"))
    b = SumoConfig(cache_dir=Path("/tmp/b"))
    assert a.digest() == b.digest()
    assert "cache_dir" not in a.canonical_json()
    assert SumoConfig(share=0.25).digest() != a.digest()


def test_scenario_path_and_link_list_coercion() -> None:
    c = SumoConfig(scenario="/some/dir", platoon_links=["m1", "m2"])
    assert c.scenario == Path("/some/dir")
    assert c.scenario_name == "dir"
    assert c.platoon_links == ("m1", "m2")


@pytest.mark.parametrize(
    "kw",
    [
        {"share": 1.5},
        {"kind": "platoon"},
        {"max_time_s": 100.0, "duration_s": 3600.0},
        {"record_every_s": 0.15},
        {"unknown": 1},
    ],
)
def test_bad_values_are_rejected(kw: dict) -> None:
    with pytest.raises(ValidationError):
        SumoConfig(**kw)


def test_greens_must_leave_cross_green() -> None:
    with pytest.raises(ValidationError):
        ArterialConfig(cycle_s=60.0, main_green_s=(55.0,) * 7)
