"""Closed-form facts of the acceleration functions (paper section 2 and 4)."""

import numpy as np
import pytest

from simulators.micro import models

INF = np.array([np.inf])
P = {"a_max": 1.5, "v_max": 20.0}


def test_gipps_free_acceleration_is_exactly_a_max():
    a, mode = models.gipps(
        np.array([0.0]), np.array([20.0]), INF, b=2, tau=2.05, g_min=4, dt=0.05, **P
    )
    assert a[0] == 1.5
    assert models.MODE_NAMES[mode[0]] == "free"


def test_gipps_and_helly_cap_at_v_max():
    v = np.array([19.99])
    a, _ = models.gipps(v, v, INF, b=2, tau=2.05, g_min=4, dt=0.05, **P)
    assert a[0] == pytest.approx(0.01 / 0.05)
    a, _ = models.helly(v, v, INF, alpha1=0.5, alpha2=0.25, tau=2.05, g_min=4, dt=0.05, **P)
    assert a[0] == pytest.approx(0.01 / 0.05)


@pytest.mark.parametrize("model", ["gipps", "helly", "iidm"])
def test_equilibrium_gap_gives_zero_acceleration(model):
    # a = 0 at v = v_l = v_max, g = g_min + v tau (paper, below eq. helly)
    v = np.array([20.0])
    gap = np.array([4.0 + 20.0 * 2.05])
    if model == "gipps":
        a, _ = models.gipps(v, v, gap, b=2, tau=2.05, g_min=4, dt=0.05, **P)
    elif model == "helly":
        a, _ = models.helly(v, v, gap, alpha1=0.5, alpha2=0.25, tau=2.05, g_min=4, dt=0.05, **P)
    else:
        a, _ = models.iidm(v, v, gap, b=2, tau=2.05, g_min=4, delta1=8, delta2=4, **P)
    assert a[0] == pytest.approx(0.0, abs=1e-9)


def test_iidm_free_road_is_a_star():
    v = np.array([0.0, 5.0, 10.0, 19.0, 20.0])
    a, _ = models.iidm(v, v, np.full(5, np.inf), b=2, tau=2.05, g_min=4, delta1=8, delta2=4, **P)
    np.testing.assert_allclose(a, 1.5 * (1 - (v / 20.0) ** 4))


def test_iidm_too_close_branch_uses_delta1():
    v = np.array([10.0])
    gap = np.array([10.0])  # desired gap 4 + 20.5 = 24.5 > 10
    a, mode = models.iidm(v, v, gap, b=2, tau=2.05, g_min=4, delta1=8, delta2=4, **P)
    assert a[0] == pytest.approx(1.5 * (1 - (24.5 / 10.0) ** 8))
    assert models.MODE_NAMES[mode[0]] == "too_close"


def test_iidm_free_exponent_choice():
    v, vl, gap = np.array([10.0]), np.array([10.0]), np.array([40.0])
    a_star = 1.5 * (1 - 0.5**4)
    z = 24.5 / 40.0
    a1, _ = models.iidm(v, vl, gap, b=2, tau=2.05, g_min=4, delta1=8, delta2=4, **P)
    a2, _ = models.iidm(
        v, vl, gap, b=2, tau=2.05, g_min=4, delta1=8, delta2=4, free_exponent="delta2", **P
    )
    assert a1[0] == pytest.approx(a_star * (1 - z ** (8 * 1.5 / a_star)))
    assert a2[0] == pytest.approx(a_star * (1 - z ** (4 * 1.5 / a_star)))


def test_iidm_standing_at_g_min_does_not_move():
    zero = np.array([0.0])
    a, _ = models.iidm(zero, zero, np.array([4.0]), b=2, tau=2.05, g_min=4, delta1=8, delta2=4, **P)
    assert a[0] == 0.0


def test_cah_zero_over_zero_guard_is_plain_braking():
    # leader standing with zero acceleration: first branch is 0/0 -> -v^2 / (2 g)
    a = models.cah(np.array([10.0]), np.array([0.0]), np.array([25.0]), np.array([0.0]), a_max=1.5)
    assert a[0] == pytest.approx(-100.0 / 50.0)
    a = models.cah(np.array([0.0]), np.array([0.0]), np.array([3.0]), np.array([0.0]), a_max=1.5)
    assert a[0] == 0.0


def test_cah_limit_cases():
    # equal speeds, leader accelerating less than a_max: a_CAH = a_l (second branch)
    a = models.cah(np.array([10.0]), np.array([10.0]), np.array([20.0]), np.array([0.7]), a_max=1.5)
    assert a[0] == pytest.approx(0.7)
    # leader acceleration is capped at a_max
    a = models.cah(np.array([10.0]), np.array([10.0]), np.array([20.0]), np.array([3.0]), a_max=1.5)
    assert a[0] == pytest.approx(1.5)
    # first branch: v^2 a_l / (v_l^2 - 2 g a_l) with a braking leader
    a = models.cah(np.array([8.0]), np.array([10.0]), np.array([20.0]), np.array([-1.0]), a_max=1.5)
    assert a[0] == pytest.approx(64 * -1.0 / (100 + 40))


def test_cacc_blend_is_the_paper_formula():
    a_iidm, a_cah = np.array([-3.0, 1.0]), np.array([-1.0, 0.5])
    a, _ = models.cacc_blend(a_iidm, a_cah, b=2.0, coolness=1.0)
    assert a[0] == pytest.approx(-1.0 + 2.0 * np.tanh((-3.0 + 1.0) / 2.0))
    assert a[1] == 1.0  # a_CAH <= a_IIDM: IIDM
    # coolness 0.99 (Treiber & Kesting) mixes in 1 % of IIDM
    a99, _ = models.cacc_blend(a_iidm, a_cah, b=2.0, coolness=0.99)
    assert a99[0] == pytest.approx(0.01 * -3.0 + 0.99 * a[0])
