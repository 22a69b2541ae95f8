"""Acceleration functions of the paper's car-following models, vectorized over arrays.

Every function takes arrays of the same shape (any shape: the engine uses
(replicates x vehicles)) and returns the acceleration a(t) in m/s^2 that the vehicle
would apply from the state at t. Parameters that differ per vehicle class (tau, g_min)
are arrays too; scalars broadcast.

Notation (paper Table 1): v own speed, v_l leader speed, gap g = x_l - x - l
(front-to-tail, +inf when the leader is infinitely far), a_l the leader's acceleration.

Guards, each documented where it is applied (both engines, numpy here and the numba
twin in ``kernel``, apply the same ones and print no warnings):
- Gipps: the square root's argument is clipped at 0 (it goes negative only when the gap
  is already below g_min, where the model is undefined); the result is the hardest
  braking the model allows, -(v + b tau)/dt.
- IIDM: with v = v_max the free acceleration a* is 0 and the exponent
  delta1 * a_max / a* is infinite; (g_d/g)^inf = 0 for g_d < g, so a = a*. The same
  limit is used whenever a* <= 0 (v > v_max, reachable only from an initial speed above
  v_max: the printed formula with a negative exponent would accelerate without bound).
- CAH: 0/0 when the leader stands still with zero acceleration (pipeline/errata.md); wherever the
  first branch's denominator v_l^2 - 2 g a_l is not positive the second branch is used,
  which there reduces to the plain braking term -v^2/(2 g). This is also the limit
  a_l -> 0 of the first branch, v^2 a_l / (-2 g a_l), so the guard is continuous.
  With v = 0 as well (both standing) it gives 0.

Contact, g <= 0 (touching or overlapping the leader; reached only after a collision or
from a hand-made state). Per model:
- Gipps and Helly: the printed formulas do not divide by g and are finite for every g;
  they are used as printed (Gipps with the radicand clip above). A leader that drives
  away fast enough may let the follower keep moving; otherwise it brakes hard.
- IIDM: g_d/g -> +inf as g -> 0+, so a -> -inf. That limit is returned for every g <= 0
  (mode too_close): the printed formula at g < 0 has g_d/g < 0 and would take the
  "otherwise" branch, NaN or the free acceleration into the leader. The engines' update
  v(t+dt) = max(0, v + a dt) turns it into a stop within the step: the applied (and
  recorded) acceleration is the finite -v/dt, and 0 for a standing vehicle.
- CAH: -inf for g <= 0 (the heuristic has no answer at contact; the printed second
  branch divides by g, and its limit at g -> 0+ is -inf whenever v > v_l). In eq.
  (cacc_model) a_CAH = -inf <= a_IIDM selects the first branch, a_IIDM, so a CACC
  follower at contact stops exactly like an IIDM vehicle.
A gap of +inf (the free-road head) is not contact: every interaction term is 0 there.
"""

from __future__ import annotations

import numpy as np

# cf_mode codes: which branch set the acceleration (names in MODE_NAMES)
FREE, VMAX, FOLLOW, TOO_CLOSE, CAH_BLEND, STAND = 0, 1, 2, 3, 4, 5
MODE_NAMES = ("free", "vmax", "follow", "too_close", "cah", "stand")


def gipps(
    v: np.ndarray,
    v_l: np.ndarray,
    gap: np.ndarray,
    *,
    a_max: float,
    v_max: float,
    b: float,
    tau: np.ndarray | float,
    g_min: np.ndarray | float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Paper eq. (gipps): min of a_max, the speed-limit term and the safe-speed term."""
    bt = b * tau
    with np.errstate(invalid="ignore", over="ignore"):
        radicand = np.maximum(bt * bt + v_l * v_l + 2.0 * b * (gap - g_min), 0.0)
        safe = (-v - bt + np.sqrt(radicand)) / dt
    cap = (v_max - v) / dt
    a = np.minimum(np.minimum(a_max, cap), safe)
    mode = np.where(a == safe, FOLLOW, np.where(a == cap, VMAX, FREE))
    return a, mode


def helly(
    v: np.ndarray,
    v_l: np.ndarray,
    gap: np.ndarray,
    *,
    a_max: float,
    v_max: float,
    alpha1: float,
    alpha2: float,
    tau: np.ndarray | float,
    g_min: np.ndarray | float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Paper eq. (helly): min of a_max, the speed-limit term and the linear term."""
    with np.errstate(invalid="ignore"):
        linear = alpha1 * (v_l - v) + alpha2 * (gap - g_min - v * tau)
    cap = (v_max - v) / dt
    a = np.minimum(np.minimum(a_max, cap), linear)
    mode = np.where(a == linear, FOLLOW, np.where(a == cap, VMAX, FREE))
    return a, mode


def iidm(
    v: np.ndarray,
    v_l: np.ndarray,
    gap: np.ndarray,
    *,
    a_max: float,
    v_max: float,
    b: float,
    tau: np.ndarray | float,
    g_min: np.ndarray | float,
    delta1: float,
    delta2: float,
    free_exponent: str = "delta1",
) -> tuple[np.ndarray, np.ndarray]:
    """Paper eqs. (iidm), (iidm_afree), (iidm_desired_gap).

    At contact (gap <= 0) the result is -inf, mode too_close (module docstring).
    ``free_exponent`` selects the exponent of g_d/g when g_d/g <= 1: ``delta1`` gives
    delta1 * a_max / a* as printed (the default), ``delta2`` the authors' later variant.
    """
    desired = g_min + np.maximum(0.0, v * tau + v * (v - v_l) / (2.0 * np.sqrt(a_max * b)))
    contact = ~(gap > 0.0)  # g <= 0: g_d/g = +inf, the limit g -> 0+ (module docstring)
    z = np.where(contact, np.inf, desired / np.where(contact, 1.0, gap))  # 0 for g = inf
    a_free = a_max * (1.0 - (v / v_max) ** delta2)
    too_close = z > 1.0
    exponent_base = delta1 if free_exponent == "delta1" else delta2
    positive = a_free > 0.0
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        exponent = np.where(positive, exponent_base * a_max / np.where(positive, a_free, 1.0), 1.0)
        follow = np.where(positive, a_free * (1.0 - z**exponent), a_free)
        close = a_max * (1.0 - z**delta1)
    a = np.where(too_close, close, follow)
    mode = np.where(too_close, TOO_CLOSE, np.where(np.isinf(gap), FREE, FOLLOW))
    return a, mode


def cah(
    v: np.ndarray,
    v_l: np.ndarray,
    gap: np.ndarray,
    a_l: np.ndarray,
    *,
    a_max: float,
) -> np.ndarray:
    """Constant-acceleration heuristic, paper eq. (a_cah), with the 0/0 guard above.

    -inf at contact (gap <= 0, module docstring).
    """
    a_lead = np.minimum(a_l, a_max)
    # (v - v_l)^2 Theta(v - v_l) = max(v - v_l, 0)^2 (Theta(0) = 1 multiplies a zero)
    closing = np.maximum(v - v_l, 0.0)
    contact = ~(gap > 0.0)
    safe_gap = np.where(contact, 1.0, gap)
    with np.errstate(invalid="ignore"):  # inf gap times 0 acceleration
        denom = v_l * v_l - 2.0 * safe_gap * a_lead
        first = (v_l * (v - v_l) <= -2.0 * safe_gap * a_lead) & (denom > 0.0)
    branch1 = v * v * a_lead / np.where(first, denom, 1.0)
    branch2 = a_lead - closing * closing / (2.0 * safe_gap)
    return np.where(contact, -np.inf, np.where(first, branch1, branch2))


def cacc_blend(
    a_iidm: np.ndarray, a_cah: np.ndarray, *, b: float, coolness: float
) -> tuple[np.ndarray, np.ndarray]:
    """Paper eq. (cacc_model), generalized by the coolness c of Treiber & Kesting.

    With c = 1 (the paper) this is exactly the printed formula; c < 1 gives
    (1 - c) a_IIDM + c (a_CAH + b tanh((a_IIDM - a_CAH) / b)) in the second branch.
    """
    with np.errstate(invalid="ignore"):  # -inf - -inf at contact, where IIDM is used
        heuristic = a_cah + b * np.tanh((a_iidm - a_cah) / b)
    # c = 1 exactly as printed: (1 - c) a_IIDM would be 0 * -inf = NaN if a_IIDM = -inf
    blended = heuristic if coolness == 1.0 else (1.0 - coolness) * a_iidm + coolness * heuristic
    use_iidm = a_cah <= a_iidm
    a = np.where(use_iidm, a_iidm, blended)
    return a, np.where(use_iidm, -1, CAH_BLEND)
