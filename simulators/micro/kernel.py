"""Compiled (numba) twin of ``engine.run_batch``: the same model, one vehicle at a time.

The numpy engine advances (B x N) arrays per step; this kernel walks each replicate's
queue head to tail inside compiled code, keeping the leader's state at t in locals so
that the update is still synchronous (every vehicle sees its leader's state at t). It
exists for speed (sweeps of thousands of runs); ``tests/simulators/micro/test_kernel.py``
checks that both engines give the same crossings and trajectories (to round-off: the
compiled power function may differ from numpy's in the last bit).

Conventions are those of ``engine`` and ``models``; see their docstrings. Degenerate
states (a gap of 0 or below, v = v_max, a standing leader with zero acceleration in CAH)
give the same values as ``models`` (its docstring, "Guards" and "Contact"): no division
by a zero gap is ever evaluated, so numba raises no ZeroDivisionError.

The initial state and the output containers come from ``state``; this module does not
import ``engine`` (``engine.run_batch`` imports this one lazily).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from simulators.micro import models
from simulators.micro.config import MicroConfig
from simulators.micro.state import Crossings, InitialState, Trace, initial_state

GIPPS, IIDM, HELLY = 0, 1, 2
MODEL_CODES = {"gipps": GIPPS, "iidm": IIDM, "helly": HELLY}


@njit(cache=True, inline="always")
def _power(base: float, exponent: float) -> float:
    # integer exponents of the paper's defaults (delta1 = 8, delta2 = 4) by squaring
    if exponent == 8.0:
        b2 = base * base
        b4 = b2 * b2
        return b4 * b4
    if exponent == 4.0:
        b2 = base * base
        return b2 * b2
    if exponent == 2.0:
        return base * base
    if base == 0.0:
        return 0.0
    return math.pow(base, exponent)


@njit(cache=True, inline="always")
def _iidm(v, v_l, gap, a_max, v_max, b, tau, g_min, delta1, delta2, exp_base, sqrt_ab):
    desired = g_min + max(0.0, v * tau + v * (v - v_l) / (2.0 * sqrt_ab))
    # contact (gap <= 0): g_d/g = +inf, so a = -inf (models docstring); 0 for gap = inf
    z = desired / gap if gap > 0.0 else math.inf
    a_free = a_max * (1.0 - _power(v / v_max, delta2))
    if z > 1.0:
        return a_max * (1.0 - _power(z, delta1)), models.TOO_CLOSE
    mode = models.FREE if math.isinf(gap) else models.FOLLOW
    if a_free > 0.0 and z > 0.0:
        return a_free * (1.0 - math.pow(z, exp_base * a_max / a_free)), mode
    return a_free, mode


@njit(cache=True, inline="always")
def _cah(v, v_l, gap, a_l, a_max):
    # a CACC follower always has a real (finite) gap; same 0/0 guard as models.cah,
    # and the same -inf at contact (gap <= 0)
    if not gap > 0.0:
        return -math.inf
    a_lead = min(a_l, a_max)
    denom = v_l * v_l - 2.0 * gap * a_lead
    if v_l * (v - v_l) <= -2.0 * gap * a_lead and denom > 0.0:
        return v * v * a_lead / denom
    closing = max(v - v_l, 0.0)
    return a_lead - closing * closing / (2.0 * gap)


@njit(cache=True, nogil=True)
def run_kernel(
    model,
    a_max,
    v_max,
    b,
    dt,
    length,
    delta1,
    delta2,
    exp_base,
    alpha1,
    alpha2,
    cacc_tau,
    cacc_g_min,
    cah_enabled,
    coolness,
    no_creep,
    tau,  # (B, N)
    g_min,  # (B, N)
    cacc_follow,  # (B, N) bool
    x0,  # (B, N) initial positions
    v0,  # (B, N) initial speeds
    lead_x0,  # (B,) head's leader position (inf on the free road)
    lead_v,  # (B,)
    lead_speed,  # the virtual free-road leader's speed (0 when it does not move)
    detectors,  # (D,)
    n_steps,
    every,
    rec_x,  # (B, N, R) or (0, 0, 0)
    rec_v,
    rec_a,
    rec_gap,
    rec_mode,
    out_rep,  # (C,) crossing outputs, C = B * N * D
    out_det,
    out_veh,
    out_t,
    out_v,
    out_gap,
):
    n_batch, n_veh = tau.shape
    n_det = detectors.shape[0]
    sqrt_ab = math.sqrt(a_max * b)
    n_cross = 0
    x = np.empty(n_veh)
    v = np.empty(n_veh)
    a_prev = np.empty(n_veh)
    for r in range(n_batch):
        for i in range(n_veh):
            x[i] = x0[r, i]
            v[i] = v0[r, i]
            a_prev[i] = 0.0
        lx = lead_x0[r]
        lv = lead_v[r]
        for k in range(n_steps + 1):
            recording = every > 0 and k % every == 0
            rec = k // every if every > 0 else 0
            lx_new = lx + lead_speed * dt
            # the leader's state at t, kept before the leader is overwritten
            xl_old, vl_old, al_old = lx, lv, 0.0
            xl_new = lx_new
            for i in range(n_veh):
                xi, vi = x[i], v[i]
                gap = xl_old - xi - length
                if no_creep and i > 0 and vi == 0.0 and vl_old == 0.0:
                    a, mode = 0.0, models.STAND
                elif cacc_follow[r, i]:
                    a, mode = _iidm(
                        vi, vl_old, gap, a_max, v_max, b, cacc_tau, cacc_g_min,
                        delta1, delta2, exp_base, sqrt_ab,
                    )  # fmt: skip
                    if cah_enabled:
                        a_cah = _cah(vi, vl_old, gap, al_old, a_max)
                        if a_cah > a:
                            heuristic = a_cah + b * math.tanh((a - a_cah) / b)
                            if coolness != 1.0:  # as models.cacc_blend: no 0 * -inf
                                heuristic = (1.0 - coolness) * a + coolness * heuristic
                            a = heuristic
                            mode = models.CAH_BLEND
                elif model == GIPPS:
                    bt = b * tau[r, i]
                    rad = max(bt * bt + vl_old * vl_old + 2.0 * b * (gap - g_min[r, i]), 0.0)
                    safe = (-vi - bt + math.sqrt(rad)) / dt
                    cap = (v_max - vi) / dt
                    a = min(min(a_max, cap), safe)
                    mode = models.FOLLOW if a == safe else (
                        models.VMAX if a == cap else models.FREE
                    )  # fmt: skip
                elif model == HELLY:
                    lin = alpha1 * (vl_old - vi) + alpha2 * (gap - g_min[r, i] - vi * tau[r, i])
                    cap = (v_max - vi) / dt
                    a = min(min(a_max, cap), lin)
                    mode = models.FOLLOW if a == lin else (
                        models.VMAX if a == cap else models.FREE
                    )  # fmt: skip
                else:
                    a, mode = _iidm(
                        vi, vl_old, gap, a_max, v_max, b, tau[r, i], g_min[r, i],
                        delta1, delta2, exp_base, sqrt_ab,
                    )  # fmt: skip
                v_new = max(vi + a * dt, 0.0)
                a_app = max(a, -vi / dt)
                if recording:
                    rec_x[r, i, rec] = xi
                    rec_v[r, i, rec] = vi
                    rec_a[r, i, rec] = a_app
                    rec_gap[r, i, rec] = gap if not math.isinf(gap) else np.nan
                    rec_mode[r, i, rec] = mode
                if k == n_steps:
                    xl_old, vl_old, al_old = xi, vi, a_prev[i]
                    continue
                x_new = xi + 0.5 * (vi + v_new) * dt
                for j in range(n_det):
                    d = detectors[j]
                    if xi <= d and x_new > d:
                        dist = d - xi
                        s = 0.0
                        if dist > 0.0:
                            root = math.sqrt(max(vi * vi + 2.0 * a_app * dist, 0.0))
                            s = 2.0 * dist / (vi + root)
                        s = min(max(s, 0.0), dt)
                        gap_new = xl_new - x_new - length
                        out_rep[n_cross] = r
                        out_det[n_cross] = j
                        out_veh[n_cross] = i
                        out_t[n_cross] = k * dt + s
                        out_v[n_cross] = vi + a_app * s
                        if math.isinf(gap):
                            out_gap[n_cross] = np.nan
                        else:
                            out_gap[n_cross] = gap + (gap_new - gap) * (s / dt)
                        n_cross += 1
                # this vehicle is the next one's leader: keep its state at t
                xl_old, vl_old, al_old = xi, vi, a_prev[i]
                xl_new = x_new
                x[i] = x_new
                v[i] = v_new
                a_prev[i] = a_app
            lx = lx_new
    return n_cross


def run_batch_compiled(
    config: MicroConfig, patterns: list[str], init: InitialState | None = None
) -> tuple[Crossings, Trace]:
    """Same inputs and outputs as ``engine.run_batch``, through the compiled kernel."""
    if init is None:
        init = initial_state(config, patterns)
    n_batch, n_veh = init.x.shape
    detectors = np.asarray(config.detectors_m, dtype=float)
    every = config.record_every
    n_rec = (config.n_steps // every + 1) if every > 0 else 0
    shape = (n_batch, n_veh, n_rec) if n_rec else (0, 0, 0)
    rec = [np.empty(shape) for _ in range(4)]
    rec_mode = np.empty(shape, dtype=np.int8)
    capacity = n_batch * n_veh * len(detectors)
    out_int = [np.empty(capacity, dtype=np.int64) for _ in range(3)]
    out_float = [np.empty(capacity) for _ in range(3)]
    n = run_kernel(
        MODEL_CODES[config.model],
        config.a_max_mps2,
        config.v_max_mps,
        config.b_mps2,
        config.dt_s,
        config.length_m,
        config.delta1,
        config.delta2,
        config.delta1 if config.iidm_free_exponent == "delta1" else config.delta2,
        config.alpha1_per_s,
        config.alpha2_per_s2,
        config.cacc.tau_s,
        config.cacc.g_min_m,
        config.cah_enabled,
        config.cacc_coolness,
        config.no_creep,
        init.veh.tau,
        init.veh.g_min,
        init.veh.cacc_follow,
        init.x,
        init.v,
        init.lead_x,
        init.lead_v,
        init.lead_speed,
        detectors,
        config.n_steps,
        every,
        *rec,
        rec_mode,
        *out_int,
        *out_float,
    )
    crossings = Crossings(*(a[:n] for a in out_int), *(a[:n] for a in out_float))
    trace = Trace(
        t=np.arange(n_rec) * every * config.dt_s if n_rec else np.zeros(0),
        x=rec[0], v=rec[1], a=rec[2], gap=rec[3], mode=rec_mode,
    )  # fmt: skip
    return crossings, trace
