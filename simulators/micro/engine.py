"""Batched car-following engine: B orderings of one experiment advance as (B x N) arrays.

Conventions (paper section 2, pipeline/errata.md "Car-following experiments"):
- t = 0 is the start of green. The queue stands with the head's front at the first
  signal (x = 0) and each vehicle its own g_min behind its leader (plus v*tau when
  ``initial_speed_mps`` > 0, the equilibrium gap at that speed).
- Vehicle i's leader is vehicle i - 1; the head's leader is the blocking vehicle of the
  red-light experiment (standing at signal_distance + l + g_min of the head, so the head
  stops with its front at the second signal), or infinitely far on the free road.
- All vehicles update synchronously from the state at t (eqs. 2.1-2.2):
  v(t+dt) = max(0, v + a dt), x(t+dt) = x + (v(t) + v(t+dt)) dt / 2.
  The acceleration recorded and used as "the leader's acceleration" by CAH is the one
  actually applied, max(a, -v/dt) = (v(t+dt) - v(t)) / dt after the v >= 0 clip.
- A standing vehicle behind a standing leader does not creep (a = 0), except the head.
- Degenerate states (gap <= 0, v = v_max, CAH's 0/0) follow ``models`` ("Guards",
  "Contact"); at contact IIDM and CACC return a = -inf, which the update turns into a
  stop within the step (applied and recorded a = -v/dt). ``kernel`` gives the same values.
- A detector at position d is crossed in the step where x(t) <= d < x(t+dt); the crossing
  time is exact for the step's constant acceleration (solves x + v s + a s^2/2 = d),
  speed is v + a s, the gap is interpolated linearly inside the step.

Each row of the batch is computed with elementwise operations only, so a batch gives
exactly the numbers of B separate single runs.
"""

from __future__ import annotations

import numpy as np

from simulators.micro import models
from simulators.micro.config import MicroConfig
from simulators.micro.state import (
    Crossings,
    InitialState,
    Trace,
    VehicleArrays,
    initial_state,
    vehicle_arrays,
)

__all__ = [
    "Crossings",
    "InitialState",
    "Trace",
    "VehicleArrays",
    "initial_state",
    "run_batch",
    "run_batch_numpy",
    "vehicle_arrays",
]


def run_batch(
    config: MicroConfig, patterns: list[str], init: InitialState | None = None
) -> tuple[Crossings, Trace]:
    """Advance every ordering of ``patterns`` through ``config.duration_s``.

    ``init`` replaces the standing queue of ``initial_state`` (tests of hand-made states).
    The compiled kernel is imported here, not at module level, so that importing the
    package (the CLI, a numpy-engine run) does not load numba.
    """
    if config.engine == "numba":
        from simulators.micro.kernel import run_batch_compiled

        return run_batch_compiled(config, patterns, init)
    return run_batch_numpy(config, patterns, init)


def run_batch_numpy(
    config: MicroConfig, patterns: list[str], init: InitialState | None = None
) -> tuple[Crossings, Trace]:
    """The reference engine: (B x N) numpy arrays, one array operation per model term."""
    if init is None:
        init = initial_state(config, patterns)
    veh, x, v = init.veh, init.x, init.v
    lead_x, lead_v = init.lead_x, init.lead_v
    n_batch, n_veh = x.shape
    dt, length = config.dt_s, config.length_m
    a_prev = np.zeros_like(v)
    any_cacc_follow = bool(veh.cacc_follow.any())

    detectors = np.asarray(config.detectors_m, dtype=float)
    n_steps = config.n_steps
    every = config.record_every
    n_rec = (n_steps // every + 1) if every > 0 else 0
    shape = (n_batch, n_veh, n_rec) if n_rec else (0, 0, 0)
    trace = Trace(
        t=np.arange(n_rec) * every * dt if n_rec else np.zeros(0),
        x=np.empty(shape),
        v=np.empty(shape),
        a=np.empty(shape),
        gap=np.empty(shape),
        mode=np.empty(shape, dtype=np.int8),
    )
    found: list[tuple[np.ndarray, ...]] = []

    x_l = np.empty_like(x)
    v_l = np.empty_like(v)
    a_l = np.empty_like(v)
    for k in range(n_steps + 1):
        x_l[:, 0] = lead_x
        x_l[:, 1:] = x[:, :-1]
        v_l[:, 0] = lead_v
        v_l[:, 1:] = v[:, :-1]
        gap = x_l - x - length

        a, mode = _base_acceleration(config, v, v_l, gap, veh)
        if any_cacc_follow:
            a_l[:, 0] = 0.0
            a_l[:, 1:] = a_prev[:, :-1]
            a, mode = _cacc(config, v, v_l, gap, a_l, a, mode, veh.cacc_follow)
        if config.no_creep:
            stand = (v == 0.0) & (v_l == 0.0)
            stand[:, 0] = False  # the head has no real leader
            a = np.where(stand, 0.0, a)
            mode = np.where(stand, models.STAND, mode)

        v_new = np.maximum(v + a * dt, 0.0)
        a_applied = np.maximum(a, -v / dt)  # = (v_new - v) / dt, exact when not clipped

        if every > 0 and k % every == 0:
            r = k // every
            trace.x[:, :, r], trace.v[:, :, r], trace.a[:, :, r] = x, v, a_applied
            trace.mode[:, :, r] = mode
            trace.gap[:, :, r] = np.where(np.isinf(gap), np.nan, gap)
        if k == n_steps:
            break

        x_new = x + 0.5 * (v + v_new) * dt
        lead_x = lead_x + init.lead_speed * dt
        gap_new_lead = lead_x - x_new[:, 0] - length  # inf on the free road
        for j, d in enumerate(detectors):
            hit = (x <= d) & (x_new > d)
            if hit.any():
                found.append(
                    _crossings(
                        hit, j, d, k * dt, dt, x, v, a_applied, gap, x_new, gap_new_lead, length
                    )
                )
        x, v, a_prev = x_new, v_new, a_applied

    if found:
        cols = [np.concatenate(c) for c in zip(*found, strict=True)]
    else:
        cols = [np.zeros(0, dtype=int)] * 3 + [np.zeros(0)] * 3
    return Crossings(*cols), trace


def _base_acceleration(
    config: MicroConfig,
    v: np.ndarray,
    v_l: np.ndarray,
    gap: np.ndarray,
    veh: VehicleArrays,
) -> tuple[np.ndarray, np.ndarray]:
    common = {"a_max": config.a_max_mps2, "v_max": config.v_max_mps}
    if config.model == "gipps":
        return models.gipps(
            v, v_l, gap, b=config.b_mps2, tau=veh.tau, g_min=veh.g_min, dt=config.dt_s, **common
        )
    if config.model == "helly":
        return models.helly(
            v,
            v_l,
            gap,
            alpha1=config.alpha1_per_s,
            alpha2=config.alpha2_per_s2,
            tau=veh.tau,
            g_min=veh.g_min,
            dt=config.dt_s,
            **common,
        )
    return models.iidm(
        v,
        v_l,
        gap,
        b=config.b_mps2,
        tau=veh.tau,
        g_min=veh.g_min,
        delta1=config.delta1,
        delta2=config.delta2,
        free_exponent=config.iidm_free_exponent,
        **common,
    )


def _cacc(
    config: MicroConfig,
    v: np.ndarray,
    v_l: np.ndarray,
    gap: np.ndarray,
    a_l: np.ndarray,
    a_base: np.ndarray,
    mode_base: np.ndarray,
    cacc_follow: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """CACC behind CACC: IIDM with the CACC tau and g_min, blended with CAH."""
    a_iidm, mode_iidm = models.iidm(
        v,
        v_l,
        gap,
        a_max=config.a_max_mps2,
        v_max=config.v_max_mps,
        b=config.b_mps2,
        tau=config.cacc.tau_s,
        g_min=config.cacc.g_min_m,
        delta1=config.delta1,
        delta2=config.delta2,
        free_exponent=config.iidm_free_exponent,
    )
    if config.cah_enabled:
        a_cah = models.cah(v, v_l, gap, a_l, a_max=config.a_max_mps2)
        a_cacc, blend_mode = models.cacc_blend(
            a_iidm, a_cah, b=config.b_mps2, coolness=config.cacc_coolness
        )
        mode_cacc = np.where(blend_mode >= 0, blend_mode, mode_iidm)
    else:
        a_cacc, mode_cacc = a_iidm, mode_iidm
    return (
        np.where(cacc_follow, a_cacc, a_base),
        np.where(cacc_follow, mode_cacc, mode_base),
    )


def _crossings(
    hit: np.ndarray,
    detector: int,
    d: float,
    t0: float,
    dt: float,
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    gap: np.ndarray,
    x_new: np.ndarray,
    gap_new_lead: np.ndarray,
    length: float,
) -> tuple[np.ndarray, ...]:
    rep, veh = np.nonzero(hit)
    dist = d - x[rep, veh]
    v0, a0 = v[rep, veh], a[rep, veh]
    root = np.sqrt(np.maximum(v0 * v0 + 2.0 * a0 * dist, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(dist > 0.0, 2.0 * dist / (v0 + root), 0.0)
    s = np.clip(s, 0.0, dt)
    # gap at t + dt: the leader's new position (the blocking vehicle for the head)
    x_lead_new = np.where(veh > 0, x_new[rep, np.maximum(veh - 1, 0)], np.nan)
    gap_new = np.where(veh == 0, gap_new_lead[rep], x_lead_new - x_new[rep, veh] - length)
    g0 = gap[rep, veh]
    frac = s / dt
    with np.errstate(invalid="ignore"):  # inf - inf for the free-road head
        gap_at = np.where(np.isinf(g0), np.nan, g0 + (gap_new - g0) * frac)
    return (
        rep,
        np.full(rep.shape, detector),
        veh,
        t0 + s,
        v0 + a0 * s,
        gap_at,
    )
