"""Degenerate states through both engines: the same value, derived by hand, and no warning.

Each case is one step (duration = dt) from a hand-made ``InitialState``: positions and
speeds chosen so that a gap is exactly 0, negative (overlap), a CAH 0/0, or v = v_max.
Expected numbers come from the paper's equations (gipps, iidm, helly, a_cah, cacc_model)
evaluated here by hand, with the choices documented in ``models`` ("Guards", "Contact").
Defaults: dt 0.05 s, l 5 m, a_max 1.5, b 2, v_max 20; ordinary tau 2.05 s, g_min 4 m;
ACC 1.1 s, 3 m; CACC 0.8 s, 3 m; delta1 8, delta2 4; Helly alpha1 0.5, alpha2 0.25.
"""

import math
import warnings

import numpy as np
import pytest

from simulators.micro import MicroConfig, models
from simulators.micro.engine import run_batch_numpy
from simulators.micro.kernel import run_batch_compiled
from simulators.micro.state import InitialState, Trace, vehicle_arrays

DT = 0.05
ENGINES = {"numpy": run_batch_numpy, "numba": run_batch_compiled}


def one_step(pattern: str, x: list[float], v: list[float], **kw) -> dict[str, Trace]:
    """Both engines' traces of one step from positions ``x`` and speeds ``v`` (head first)."""
    cfg = MicroConfig(
        experiment="free_road",
        placement="pattern",
        pattern=pattern,
        n_vehicles=len(pattern),
        duration_s=DT,
        record_quantum=None,
        **kw,
    )
    traces = {}
    for name, run in ENGINES.items():
        init = InitialState(
            veh=vehicle_arrays(cfg, [pattern]),
            x=np.array([x], dtype=float),
            v=np.array([v], dtype=float),
            lead_x=np.array([np.inf]),  # free road: the head's leader is infinitely far
            lead_v=np.array([cfg.v_max_mps]),
            lead_speed=0.0,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a printed RuntimeWarning fails the test
            _, traces[name] = run(cfg, [pattern], init)
    return traces


def applied(traces: dict[str, Trace], veh: int) -> float:
    """The follower's applied acceleration at t = 0, equal in both engines."""
    a = {name: tr.a[0, veh, 0] for name, tr in traces.items()}
    assert a["numpy"] == a["numba"], a
    for tr in traces.values():
        assert np.isfinite(tr.x).all() and np.isfinite(tr.v).all() and np.isfinite(tr.a).all()
    return a["numpy"]


def mode(traces: dict[str, Trace], veh: int) -> str:
    m = {name: models.MODE_NAMES[tr.mode[0, veh, 0]] for name, tr in traces.items()}
    assert m["numpy"] == m["numba"], m
    return m["numpy"]


# ---- IIDM and CACC at contact: stop within the step (a = -inf, applied -v/dt)


@pytest.mark.parametrize("gap", [0.0, -1.0, -7.5])
def test_iidm_at_contact_stops_within_the_step(gap):
    # follower 5 m (one length) plus `gap` behind the head, both at 5 m/s
    tr = one_step("OO", [0.0, -5.0 - gap], [5.0, 5.0], model="iidm")
    assert applied(tr, 1) == -5.0 / DT  # g_d/g -> +inf: a -> -inf, clipped to v = 0
    assert mode(tr, 1) == "too_close"
    for t in tr.values():
        assert t.v[0, 1, 1] == 0.0
        assert t.x[0, 1, 1] == -5.0 - gap + 0.5 * 5.0 * DT
    # the head (infinite gap) is unaffected: a* = a_max (1 - (5/20)^4)
    assert applied(tr, 0) == 1.5 * (1.0 - (5.0 / 20.0) ** 4)


def test_iidm_standing_at_contact_stays_standing():
    tr = one_step("OO", [0.0, -5.0], [0.0, 0.0], model="iidm", no_creep=False)
    assert applied(tr, 1) == 0.0
    assert mode(tr, 1) == "too_close"


@pytest.mark.parametrize("v_follower", [8.0, 5.0, 3.0])  # closing, equal, leader faster
@pytest.mark.parametrize("base", ["gipps", "iidm", "helly"])
def test_cacc_at_contact_stops_like_iidm(base, v_follower):
    # C behind C: the CACC model (IIDM blended with CAH) whatever the base model.
    # a_CAH = -inf at contact <= a_IIDM = -inf: eq. (cacc_model) takes a_IIDM -> stop.
    # (The literal g -> 0+ limit with a faster leader would be a_CAH - b = -2: not taken.)
    tr = one_step("CC", [0.0, -5.0], [5.0, v_follower], model=base)
    assert applied(tr, 1) == -v_follower / DT
    assert mode(tr, 1) == "too_close"


# ---- CAH 0/0: standing leader with zero acceleration


def test_cah_standing_leader_zero_acceleration_is_plain_braking():
    # leader standing, a_l = 0 (t = 0): eq. (a_cah) first branch is 0/0; the guard gives
    # -v^2/(2g) = -100/50 = -2. IIDM (CACC tau 0.8, g_min 3) brakes harder, so the blend
    # a_CAH + b tanh((a_IIDM - a_CAH)/b) applies.
    v, gap = 10.0, 25.0
    tr = one_step("CC", [0.0, -5.0 - gap], [0.0, v], model="iidm")
    a_cah = -(v**2) / (2 * gap)
    g_d = 3.0 + v * 0.8 + v * (v - 0.0) / (2 * math.sqrt(1.5 * 2.0))
    a_iidm = 1.5 * (1 - (g_d / gap) ** 8)
    assert a_cah > a_iidm
    expected = a_cah + 2.0 * math.tanh((a_iidm - a_cah) / 2.0)
    assert applied(tr, 1) == pytest.approx(expected, rel=1e-14)
    assert mode(tr, 1) == "cah"


@pytest.mark.parametrize(
    ("gap", "expected_a", "expected_mode"),
    [
        (3.0, 0.0, "follow"),  # g = g_min: a_IIDM = a_max (1 - 1^8) = 0 >= a_CAH = 0
        (5.0, 1.5 * (1 - 0.6**8), "follow"),  # a_IIDM > a_CAH = 0
        (2.0, 0.0, "cah"),  # a_IIDM = 1.5 (1 - 1.5^8) < a_CAH = 0: blend ~ -2, clipped
    ],
)
def test_cah_both_standing_zero_acceleration(gap, expected_a, expected_mode):
    # v = v_l = 0, a_l = 0: a_CAH = 0 (guarded 0/0); creeping allowed so the model acts
    tr = one_step("CC", [0.0, -5.0 - gap], [0.0, 0.0], model="iidm", no_creep=False)
    assert applied(tr, 1) == pytest.approx(expected_a, abs=1e-15)
    assert mode(tr, 1) == expected_mode


# ---- Gipps and Helly at contact: the printed formulas (finite for every gap)


@pytest.mark.parametrize("gap", [0.0, -1.0])
def test_gipps_at_contact_is_the_printed_formula(gap):
    v = 5.0
    tr = one_step("OO", [0.0, -5.0 - gap], [v, v], model="gipps")
    bt = 2.0 * 2.05
    safe = (-v - bt + math.sqrt(bt**2 + v**2 + 2 * 2.0 * (gap - 4.0))) / DT
    assert -v / DT < safe < 0  # brakes hard but not to a stop (the leader moves)
    assert applied(tr, 1) == pytest.approx(safe, rel=1e-14)
    assert mode(tr, 1) == "follow"


def test_gipps_deep_overlap_clips_the_radicand_and_stops():
    # gap -10: (b tau)^2 + v_l^2 + 2b(g - g_min) = 16.81 + 25 - 56 < 0 -> sqrt(0):
    # -(v + b tau)/dt = -182 m/s^2, below -v/dt, so the vehicle stops within the step
    tr = one_step("OO", [0.0, 5.0], [5.0, 5.0], model="gipps")
    assert applied(tr, 1) == -5.0 / DT
    for t in tr.values():
        assert t.v[0, 1, 1] == 0.0


@pytest.mark.parametrize("gap", [0.0, -1.0])
def test_helly_at_contact_is_the_printed_formula(gap):
    v = 5.0
    tr = one_step("OO", [0.0, -5.0 - gap], [v, v], model="helly")
    linear = 0.5 * (v - v) + 0.25 * (gap - 4.0 - v * 2.05)  # -3.5625 at gap 0
    assert applied(tr, 1) == pytest.approx(linear, rel=1e-14)
    assert mode(tr, 1) == "follow"


# ---- v = v_max


@pytest.mark.parametrize(
    ("model", "head_mode", "follower_mode"),
    [("gipps", "vmax", "vmax"), ("helly", "vmax", "vmax"), ("iidm", "free", "follow")],
)
def test_at_v_max_acceleration_is_exactly_zero(model, head_mode, follower_mode):
    # Gipps/Helly: (v_max - v)/dt = 0 is the minimum; IIDM: a* = 0, the exponent
    # delta1 a_max / a* is infinite, (g_d/g)^inf = 0 for g_d/g = 45/105 < 1, a = a* = 0
    tr = one_step("OO", [0.0, -110.0], [20.0, 20.0], model=model)
    assert applied(tr, 0) == 0.0 and applied(tr, 1) == 0.0
    assert mode(tr, 0) == head_mode and mode(tr, 1) == follower_mode


# ---- the model functions themselves (numpy) at contact


def test_model_functions_at_contact():
    one = np.array([5.0])
    for g in (0.0, -2.0):
        gap = np.array([g])
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            a, m = models.iidm(
                one, one, gap, a_max=1.5, v_max=20.0, b=2.0, tau=2.05, g_min=4.0, delta1=8,
                delta2=4,
            )  # fmt: skip
            a_cah = models.cah(one, one, gap, np.array([0.0]), a_max=1.5)
            a_cacc, blend = models.cacc_blend(a, a_cah, b=2.0, coolness=1.0)
        assert a[0] == -np.inf and models.MODE_NAMES[m[0]] == "too_close"
        assert a_cah[0] == -np.inf
        assert a_cacc[0] == -np.inf and blend[0] == -1  # the IIDM branch
