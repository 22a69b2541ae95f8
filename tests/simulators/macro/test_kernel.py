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


# ---------------------------------------------------------------- one step by hand
# Three links of 5 m, one step of 0.05 s from a hand-made state, against the paper's
# equations evaluated by hand (section 3: eq. macro_rho, macro_speed, macro_gipps,
# macro_iidm0 .. macro_iidm_desired_gap, macro_helly; Tables 1, 2, 4): these numbers were
# worked out with a calculator from the printed formulas, not by running this code.
#   link 1: rho = 1/11 (g = 6 m),  V = 10 m/s;  its leader is link 2
#   link 2: rho = 1/20 (g = 15 m), V = 5 m/s;   its leader is link 3
#   link 3: rho = 1/25 (g = 20 m), V = 8 m/s;   its leader V_4 = v_max = 20 m/s
# f_0 = 0.2 veh/s given; f_i = rho_i V_i = (10/11, 1/4, 8/25) veh/s (the printed flux);
# convection (upwind, V_0 = V_1): V_i (V_i - V_{i-1}) / dx = (0, -5, 4.8) m/s^2.
HAND_RHO = [1 / 11, 1 / 20, 1 / 25]
HAND_V = [10.0, 5.0, 8.0]
# rho_i + dt/dx (f_{i-1} - f_i), dt/dx = 0.01 s/m
HAND_RHO_NEXT = [1 / 11 + 0.01 * (0.2 - 10 / 11), 0.05 + 0.01 * (10 / 11 - 0.25), 0.0393]
HAND_A = {
    # Gipps: min(a_max, (v_max - V)/dt, (-V - b tau + sqrt((b tau)^2 + V_l^2 + 2 b (g - g_min)))/dt)
    #   link 1: sqrt(16.81 + 25 + 8) = 7.057620; (-10 - 4.1 + 7.057620)/0.05 = -140.8476
    #   links 2, 3: the safe term is 41.4 and 341.7 m/s^2: a_max binds
    "gipps": [(-14.1 + 49.81**0.5) / 0.05, 1.5, 1.5],
    # IIDM as printed (close branch without delta1): g_d = g_min + max(0, V tau + V (V - V_l) /
    # (2 sqrt(a_max b))), 2 sqrt(3) = 3.464102
    #   link 1: g_d = 4 + 20.5 + 50/3.464102 = 38.93376 > g = 6: 1.5 (1 - 38.93376/6) = -8.23344
    #   link 2: g_d = 4 + 10.25 - 15/3.464102 = 9.919873; z = 0.661325; a* = 1.5 (1 - 1/256)
    #     = 1.494141; 12/a* = 8.031373; z^8.031373 = exp(8.031373 ln 0.661325) = 0.0361149;
    #     a = 1.494141 (1 - 0.0361149) = 1.440180
    #   link 3: g_d = 4 (the max term is negative); z = 0.2; a* = 1.5 (1 - 0.4^4) = 1.4616;
    #     a = 1.4616 (1 - 0.2^8.210181) = 1.461597
    "iidm": [-8.23344, 1.440180, 1.461597],
    # Helly: min(a_max, (v_max - V)/dt, alpha1 (V_l - V) + alpha2 (g - g_min - V tau))
    #   link 1: 0.5 (5 - 10) + 0.25 (6 - 4 - 20.5) = -7.125; links 2, 3: 1.6875, 5.9 -> 1.5
    "helly": [-7.125, 1.5, 1.5],
}


@pytest.mark.parametrize("model", MODELS)
def test_one_step_from_a_hand_made_state_is_the_printed_equations(model: str) -> None:
    config = MacroConfig.paper_literal(
        model=model, experiment="free_road", n_links=3, signal_link=2, inflow_vps=0.2,
        duration_s=0.05, record_every=0,
    )  # fmt: skip
    tr = integrate(config, np.array(HAND_RHO), np.array(HAND_V))
    conv = np.array([0.0, -5.0, 4.8])
    expected_v = np.array(HAND_V) + 0.05 * (np.array(HAND_A[model]) - conv)
    np.testing.assert_allclose(tr.v_final, expected_v, rtol=0, atol=1e-6)  # a to 2e-5
    np.testing.assert_allclose(tr.rho_final, HAND_RHO_NEXT, rtol=1e-12)
    # the detector sits at the upstream end of link 2: it sees f_1 = 10/11 veh/s
    assert tr.det_f[0] == pytest.approx(10 / 11, rel=1e-12)
    assert (tr.inflow_veh, tr.outflow_veh) == pytest.approx((0.2 * 0.05, 0.32 * 0.05))


def test_supply_limited_flux_is_the_cell_transmission_minimum() -> None:
    """The default flux: f_i = min(rho_i V_i, w (rho_J - rho_{i+1})), w = (g_min + l)/tau =
    9/2.05 m/s (docs/macro.md), by hand: link 2 is nearly jammed (rho = 0.1 veh/m), so its
    supply 9/2.05 (1/9 - 0.1) = 0.0487805 veh/s holds back link 1's demand 10/11 veh/s;
    link 3's supply 9/2.05 (1/9 - 1/25) = 0.312195 exceeds link 2's demand 0.1 * 2 = 0.2.
    Helly with the averaged gap (default gap_mode mean_next): link 1 sees
    g = (6 + 5)/2 = 5.5 m (link 2: 1/0.1 - 5), a = 0.5 (2 - 10) + 0.25 (5.5 - 4 - 20.5) =
    -8.75 m/s^2; convection off."""
    config = MacroConfig(
        model="helly", experiment="free_road", n_links=3, signal_link=2, inflow_vps=0.0,
        convection="none", duration_s=0.05, record_every=0,
    )  # fmt: skip
    assert (config.flux, config.gap_mode) == ("supply_limited", "mean_next")
    rho0, v0 = np.array([1 / 11, 0.1, 1 / 25]), np.array([10.0, 2.0, 8.0])
    tr = integrate(config, rho0, v0)
    w = 9 / 2.05
    f = [0.0, w * (1 / 9 - 0.1), 0.2, 8 / 25]  # f_0 .. f_3 (f_3 leaves the road: no supply)
    assert tr.det_f[0] == pytest.approx(0.0487805, abs=1e-7)
    expected_rho = [rho0[i] + 0.01 * (f[i] - f[i + 1]) for i in range(3)]
    np.testing.assert_allclose(tr.rho_final, expected_rho, rtol=1e-12)
    assert tr.v_final[0] == pytest.approx(10.0 + 0.05 * -8.75, abs=1e-12)
