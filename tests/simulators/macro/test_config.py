"""MacroConfig: the paper's defaults, the red-light link, validation."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from simulators.macro import PAPER_LITERAL, MacroConfig


def test_defaults_are_the_papers_tables() -> None:
    c = MacroConfig()
    assert (c.length_m, c.dt_s, c.v_max_mps, c.a_max_mps2, c.b_mps2) == (5.0, 0.05, 20.0, 1.5, 2.0)
    assert (c.g_min_m, c.tau_s, c.delta1, c.delta2) == (4.0, 2.05, 8.0, 4.0)
    assert (c.alpha1_per_s, c.alpha2_per_s2) == (0.5, 0.25)
    assert (c.n_links, c.dx_m, c.signal_link, c.duration_s) == (240, 5.0, 50, 60.0)
    assert c.n_steps == 1200
    assert c.rho_jam_vpm == pytest.approx(1 / 9)
    # the congested branch of the equilibrium flow: w = (g_min + l) / tau
    assert c.wave_speed_mps == pytest.approx(9 / 2.05)


def test_red_light_link_defaults_to_110_and_free_road_has_none() -> None:
    assert MacroConfig().red_light_link == 110
    assert MacroConfig(experiment="red_light", red_light_link=None).red_light_link == 110
    assert MacroConfig(experiment="free_road").red_light_link is None
    c = MacroConfig()
    assert c.link_x_m(50) == 0.0
    assert c.link_x_m(110) == 300.0  # 300 m downstream of the first signal
    with pytest.raises(ValidationError, match="free_road has no red light"):
        MacroConfig(experiment="free_road", red_light_link=110)
    with pytest.raises(ValidationError, match="red_light_link"):
        MacroConfig(red_light_link=241)


def test_paper_literal_preset() -> None:
    c = MacroConfig.paper_literal(model="gipps")
    assert c.model == "gipps"
    for name, value in PAPER_LITERAL.items():
        assert getattr(c, name) == value
    assert c.digest() != MacroConfig(model="gipps").digest()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"dt_s": 0.5},  # v_max dt / dx = 2 > 1
        {"dx_m": 0.5},
        {"a_max_mps2": 0.0},
        {"tau_s": -1.0},
        {"signal_link": 1},
        {"signal_link": 300},
        {"record_every": -1},
        {"replicates": 0},
        {"inflow_vps": -0.1},
        {"flux": "clipped"},
        {"unknown_field": 1},
        {"supply_wave_speed_mps": 150.0},  # w dt / dx > 1
    ],
)
def test_invalid_configs_are_rejected(kwargs: dict) -> None:
    with pytest.raises(ValidationError):
        MacroConfig(**kwargs)


def test_config_is_frozen_and_digest_is_stable() -> None:
    c = MacroConfig()
    with pytest.raises(ValidationError):
        c.a_max_mps2 = 2.0  # type: ignore[misc]
    assert c.digest() == MacroConfig().digest()
    assert c.digest() != MacroConfig(a_max_mps2=2.5).digest()
