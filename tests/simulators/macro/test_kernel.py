"""The macroscopic model's loop: conservation, bounds, equilibria, the printed flaws."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from simulators.macro import MacroConfig, integrate

MODELS = ("gipps", "iidm", "helly")
VARIANTS = list(
    itertools.product(
        ("paper", "supply_limited"),
        ("own", "mean_next"),
        ("one", "delta1"),
        ("upwind", "downwind", "none"),
        ("blocking", "road"),
    )
)
SHORT = {"duration_s": 30.0, "record_every": 0}


def _variant(flux: str, gap: str, exponent: str, convection: str, leader: str) -> dict:
    return {
        "flux": flux,
        "gap_mode": gap,
        "iidm_close_exponent": exponent,
        "convection": convection,
        "red_light_leader": leader,
    }


def _imbalance(config: MacroConfig, tr) -> float:
    stored_0 = tr.rho_initial.sum() * config.dx_m
    stored_t = tr.rho_final.sum() * config.dx_m
    return stored_t - stored_0 - (tr.inflow_veh - tr.outflow_veh)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("variant", VARIANTS, ids=lambda v: "-".join(v))
def test_vehicles_are_conserved_in_every_model_and_variant(model: str, variant: tuple) -> None:
    for experiment in ("red_light", "free_road"):
        config = MacroConfig(model=model, experiment=experiment, **_variant(*variant), **SHORT)
        tr = integrate(config)
        assert abs(_imbalance(config, tr)) < 1e-10
        assert tr.rho_min >= 0.0
        if config.flux == "supply_limited":
            assert tr.rho_max <= config.rho_jam_vpm


def test_conservation_with_a_given_inflow_and_outflow() -> None:
    # a long run: vehicles enter at f_0, leave at link N, and some are stored
    for flux in ("paper", "supply_limited"):
        config = MacroConfig(
            experiment="free_road",
            inflow_vps=0.3,
            duration_s=120.0,
            n_links=60,
            signal_link=20,
            record_every=0,
            flux=flux,
        )
        tr = integrate(config)
        assert tr.outflow_veh > 5.0
        if flux == "paper":
            assert tr.inflow_veh == pytest.approx(0.3 * 120.0, rel=1e-12)
        else:  # link 1 starts jammed: its supply holds f_0 back at first
            assert 20.0 < tr.inflow_veh < 0.3 * 120.0
        assert abs(_imbalance(config, tr)) < 1e-10


@pytest.mark.parametrize("model", MODELS)
def test_supply_limited_density_stays_in_zero_to_jam_at_every_step(model: str) -> None:
    config = MacroConfig(model=model, a_max_mps2=2.5, duration_s=90.0, record_every=1)
    tr = integrate(config)
    assert tr.rho_rec.min() >= 0.0
    assert tr.rho_rec.max() <= config.rho_jam_vpm
    # the queue in front of the red light is at jam density and stands still
    red = config.red_light_link - 1
    assert tr.rho_final[red] == pytest.approx(config.rho_jam_vpm, rel=1e-9)
    assert tr.v_final[red] < 1e-6


def test_paper_flux_piles_vehicles_far_above_jam_density() -> None:
    # the printed f = rho V has no supply limit: the flaw the docs warn about
    for model, factor in (("gipps", 3.0), ("helly", 10.0)):
        tr = integrate(MacroConfig.paper_literal(model=model))
        assert tr.rho_max > factor * MacroConfig().rho_jam_vpm


def test_iidm_with_own_gap_never_leaves_the_jam() -> None:
    # a = a_max (1 - g_d/g) = 0 at V = 0, g = g_min: nothing ever moves
    tr = integrate(MacroConfig(model="iidm", gap_mode="own"))
    assert tr.det_f.max() == 0.0
    assert np.all(tr.rho_final == tr.rho_initial)
    # averaging with the next (empty) link's gap releases it
    tr = integrate(MacroConfig(model="iidm", gap_mode="mean_next"))
    assert tr.det_f.sum() * 0.05 > 15.0


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("flux", ["paper", "supply_limited"])
@pytest.mark.parametrize("gap", ["own", "mean_next"])
def test_free_flow_equilibrium_stays_put_exactly(model: str, flux: str, gap: str) -> None:
    # rho = 0.015 < rho_c = 1 / (l + g_min + v_max tau) = 0.02, V = v_max: a = 0 everywhere
    rho_e = 0.015
    config = MacroConfig(
        model=model,
        experiment="free_road",
        flux=flux,
        gap_mode=gap,
        inflow_vps=rho_e * 20.0,
        duration_s=20.0,
        record_every=0,
    )
    n = config.n_links
    tr = integrate(config, np.full(n, rho_e), np.full(n, 20.0))
    np.testing.assert_allclose(tr.rho_final, rho_e, rtol=1e-12)
    np.testing.assert_allclose(tr.v_final, 20.0, rtol=1e-12)
    np.testing.assert_allclose(tr.det_f, rho_e * 20.0, rtol=1e-12)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("flux", ["paper", "supply_limited"])
@pytest.mark.parametrize("convection", ["upwind", "downwind", "none"])
def test_congested_equilibrium_stays_put_away_from_the_boundary(
    model: str, flux: str, convection: str
) -> None:
    # g = 1/rho - l = 15 m, V_e = (g - g_min) / tau: a = 0 in all three models, and the
    # supply w (rho_J - rho) equals the demand rho V_e exactly
    rho_e = 0.05
    v_e = (1 / rho_e - 5.0 - 4.0) / 2.05
    steps = 20
    config = MacroConfig(
        model=model,
        experiment="free_road",
        flux=flux,
        convection=convection,
        inflow_vps=rho_e * v_e,
        duration_s=steps * 0.05,
        record_every=0,
    )
    n = config.n_links
    tr = integrate(config, np.full(n, rho_e), np.full(n, v_e))
    # the downstream boundary (V_{N+1} = v_max) is felt one link further upstream each step
    interior = slice(0, n - steps - 2)
    np.testing.assert_allclose(tr.rho_final[interior], rho_e, rtol=1e-9)
    np.testing.assert_allclose(tr.v_final[interior], v_e, rtol=1e-9)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    model=st.sampled_from(MODELS),
    variant=st.sampled_from(VARIANTS),
    experiment=st.sampled_from(["red_light", "free_road"]),
    a_max=st.floats(0.2, 6.0),
    b=st.floats(0.3, 8.0),
    tau=st.floats(0.3, 4.0),
    g_min=st.floats(0.5, 12.0),
    delta1=st.floats(1.0, 20.0),
    delta2=st.floats(1.0, 10.0),
)
def test_no_nan_or_infinity_over_parameter_ranges(
    model: str,
    variant: tuple,
    experiment: str,
    a_max: float,
    b: float,
    tau: float,
    g_min: float,
    delta1: float,
    delta2: float,
) -> None:
    config = MacroConfig(
        model=model,
        experiment=experiment,
        a_max_mps2=a_max,
        b_mps2=b,
        tau_s=tau,
        g_min_m=g_min,
        delta1=delta1,
        delta2=delta2,
        n_links=90,
        signal_link=30,
        red_light_link=70 if experiment == "red_light" else None,
        duration_s=25.0,
        record_every=5,
        **_variant(*variant),
    )
    tr = integrate(config)
    for arr in (tr.rho_rec, tr.v_rec, tr.f_rec, tr.det_f, tr.det_v, tr.det_rho):
        assert np.all(np.isfinite(arr))
    assert tr.v_rec.min() >= 0.0 and tr.v_rec.max() <= config.v_max_mps
    assert tr.rho_min >= 0.0
    assert abs(_imbalance(config, tr)) < 1e-9
    if config.flux == "supply_limited":
        assert tr.rho_max <= config.rho_jam_vpm


def test_initial_state_must_be_valid() -> None:
    config = MacroConfig()
    n = config.n_links
    with pytest.raises(ValueError, match="one value per link"):
        integrate(config, np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="non-negative"):
        integrate(config, np.full(n, -0.1), np.zeros(n))
    with pytest.raises(ValueError, match="v_max"):
        integrate(config, np.zeros(n), np.full(n, 25.0))
