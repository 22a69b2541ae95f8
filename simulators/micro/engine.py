"""Batched car-following engine: B orderings of one experiment advance as (B x N) arrays.

Conventions (paper section 2, NOTES.md "Car-following experiments"):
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
- A detector at position d is crossed in the step where x(t) <= d < x(t+dt); the crossing
  time is exact for the step's constant acceleration (solves x + v s + a s^2/2 = d),
  speed is v + a s, the gap is interpolated linearly inside the step.

Each row of the batch is computed with elementwise operations only, so a batch gives
exactly the numbers of B separate single runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simulators.micro import models
from simulators.micro.config import MicroConfig


@dataclass
class Crossings:
    """Detector crossings: flat arrays, one entry per crossing."""

    replicate: np.ndarray  # int
    detector: np.ndarray  # index into config.detectors_m
    vehicle: np.ndarray  # int
    t: np.ndarray
    v: np.ndarray
    gap: np.ndarray  # nan when the leader is infinitely far


@dataclass
class Trace:
    """Recorded states, shape (B, N, n_records) each: run, vehicle, time; empty if not recorded."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    gap: np.ndarray
    mode: np.ndarray


@dataclass
class VehicleArrays:
    """Per-vehicle parameters of the batch, shape (B, N)."""

    tau: np.ndarray  # base-model tau: ordinary, or ACC for equipped vehicles
    g_min: np.ndarray
    cacc_follow: np.ndarray  # CACC vehicle directly behind a CACC vehicle
    vtype_code: np.ndarray  # 0 ordinary, 1 acc, 2 cacc


def vehicle_arrays(config: MicroConfig, patterns: list[str]) -> VehicleArrays:
    codes = np.array([[ord(c) for c in p] for p in patterns], dtype=np.int16)
    is_acc = codes == ord("A")
    is_cacc = codes == ord("C")
    equipped = is_acc | is_cacc
    leader_cacc = np.zeros_like(is_cacc)
    leader_cacc[:, 1:] = is_cacc[:, :-1]
    cacc_follow = is_cacc & leader_cacc
    tau = np.where(equipped, config.acc.tau_s, config.ordinary.tau_s)
    g_min = np.where(equipped, config.acc.g_min_m, config.ordinary.g_min_m)
    vtype = np.where(is_acc, 1, np.where(is_cacc, 2, 0)).astype(np.int8)
    return VehicleArrays(tau=tau, g_min=g_min, cacc_follow=cacc_follow, vtype_code=vtype)


@dataclass
class InitialState:
    veh: VehicleArrays
    x: np.ndarray  # (B, N)
    v: np.ndarray  # (B, N)
    lead_x: np.ndarray  # (B,) position of the head's leader (inf: infinitely far)
    lead_v: np.ndarray  # (B,)
    lead_speed: float  # speed at which the head's leader moves (0: it stands)


def initial_state(config: MicroConfig, patterns: list[str]) -> InitialState:
    veh = vehicle_arrays(config, patterns)
    n_batch, n_veh = veh.tau.shape
    # effective gap parameters: CACC followers keep the CACC minimal gap
    g_min_eff = np.where(veh.cacc_follow, config.cacc.g_min_m, veh.g_min)
    tau_eff = np.where(veh.cacc_follow, config.cacc.tau_s, veh.tau)
    v = np.full((n_batch, n_veh), config.initial_speed_mps)
    spacing = g_min_eff + v * tau_eff + config.length_m
    x = -np.cumsum(spacing, axis=1) + spacing[:, :1]  # head at 0
    lead_speed = 0.0
    if config.experiment == "red_light":
        lead_x = config.signal_distance_m + config.length_m + veh.g_min[:, 0]
        lead_v = np.zeros(n_batch)
    elif config.head_leader_gap_m is not None:
        lead_x = np.full(n_batch, config.head_leader_gap_m + config.length_m)
        lead_v = np.full(n_batch, config.v_max_mps)
        lead_speed = config.v_max_mps
    else:
        lead_x = np.full(n_batch, np.inf)
        lead_v = np.full(n_batch, config.v_max_mps)
    return InitialState(veh, x, v, lead_x, lead_v, lead_speed)


def run_batch(config: MicroConfig, patterns: list[str]) -> tuple[Crossings, Trace]:
    """Advance every ordering of ``patterns`` through ``config.duration_s``."""
    if config.engine == "numba":
        from simulators.micro.kernel import run_batch_compiled

        return run_batch_compiled(config, patterns)
    return run_batch_numpy(config, patterns)


def run_batch_numpy(config: MicroConfig, patterns: list[str]) -> tuple[Crossings, Trace]:
    """The reference engine: (B x N) numpy arrays, one array operation per model term."""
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
