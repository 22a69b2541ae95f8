"""The macroscopic model's time loop (paper section 3), compiled with numba.

State: density rho_i (veh/m) and speed V_i (m/s) of links i = 1..N (array index i-1).
Every step, all accelerations and fluxes are computed from the state at t, then every
link is updated synchronously:

    rho_i(t+dt) = rho_i + dt/dx (f_{i-1} - f_i)                       (eq. macro_rho)
    V_i(t+dt)   = V_i + dt (a_i - V_i (V_i - V_{i-1}) / dx)           (eq. macro_speed)

with a_i from Gipps (eq. macro_gipps), IIDM (eqs. macro_iidm0..macro_iidm_desired_gap)
or Helly (eq. macro_helly), the leader of link i being link i+1 (V_{N+1} = v_max, an
empty road beyond link N). The typos of the printed equations are read as the
derivation says: V(t) is V_i(t), rho(t + dt) is rho_i(t + dt), V_i(t + Delta) is
V_i(t + dt), "1 = 1..49" is i = 1..49.

Guards (none changes a well-posed state; each keeps a float finite):
- an empty link (rho = 0) has an infinite gap: every interaction term vanishes and the
  link is free (Gipps and Helly: min(a_max, (v_max - V)/dt); IIDM: a*). The speed of an
  empty link is still updated, as printed: it is the leader speed of the link behind.
- Gipps: the radicand (b tau)^2 + V_{i+1}^2 + 2 b (g - g_min) is clipped at 0 (it is
  negative only for g < g_min, i.e. rho > rho_J, which only the paper flux allows).
- IIDM: the gap in g_d / g is floored at 1e-6 m (g <= 0 means rho >= 1/l, again only
  with the paper flux); where a* = 0 (V = v_max) the free branch takes its limit a* = 0
  instead of dividing by zero in the exponent delta1 a_max / a*.
- every acceleration is floored at -1e12 m/s^2 so that huge IIDM powers stay finite;
  anything below -V/dt stops the link in one step anyway.
- the new speed is clipped to [0, v_max]: the micro models keep v >= 0, and the
  convective term can push V a little past v_max where the (v_max - V)/dt bound of
  Gipps and Helly does not see it.
Fluxes never go through a clip, so vehicles are conserved to round-off in every
variant: stored(T) - stored(0) = inflow - outflow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from simulators.macro.config import MacroConfig

MODEL_CODES = {"gipps": 0, "iidm": 1, "helly": 2}
CONVECTION_CODES = {"upwind": 0, "downwind": 1, "none": 2}
GAP_FLOOR_M = 1e-6
ACCEL_FLOOR_MPS2 = -1e12


@dataclass(frozen=True)
class Trajectory:
    """What one run of the loop gives back (arrays in SI units)."""

    t_rec_s: np.ndarray  # (n_rec,) recorded times
    rho_rec: np.ndarray  # (n_rec, N) density, veh/m
    v_rec: np.ndarray  # (n_rec, N) speed, m/s
    f_rec: np.ndarray  # (n_rec, N) outflow of each link from the state at t, veh/s
    det_f: np.ndarray  # (n_steps,) flux across x = 0 during step n, veh/s
    det_v: np.ndarray  # (n_steps,) speed of the link upstream of x = 0 at step n
    det_rho: np.ndarray  # (n_steps,) density of that link at step n
    rho_initial: np.ndarray
    rho_final: np.ndarray
    v_final: np.ndarray
    inflow_veh: float  # integral of f_0 over the run
    outflow_veh: float  # integral of f_N over the run
    rho_max: float  # largest density seen in any link at any step
    rho_min: float  # smallest density seen in any link at any step


def initial_state(config: MacroConfig) -> tuple[np.ndarray, np.ndarray]:
    """The paper's initial condition: jam upstream of the first signal, empty road
    downstream, every speed 0."""
    rho = np.zeros(config.n_links)
    rho[: config.signal_link - 1] = config.rho_jam_vpm
    return rho, np.zeros(config.n_links)


def integrate(
    config: MacroConfig,
    rho0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
) -> Trajectory:
    """Run the loop from the paper's initial state, or from ``rho0`` / ``v0`` if given."""
    rho_init, v_init = initial_state(config)
    rho = np.array(rho_init if rho0 is None else rho0, dtype=np.float64, copy=True)
    v = np.array(v_init if v0 is None else v0, dtype=np.float64, copy=True)
    if rho.shape != (config.n_links,) or v.shape != (config.n_links,):
        raise ValueError("rho0 and v0 must have one value per link")
    if not (np.all(np.isfinite(rho)) and np.all(rho >= 0)):
        raise ValueError("rho0 must be finite and non-negative")
    if not (np.all(np.isfinite(v)) and np.all(v >= 0) and np.all(v <= config.v_max_mps)):
        raise ValueError("v0 must lie in [0, v_max]")
    rho_start = rho.copy()
    n_steps = config.n_steps
    every = config.record_every
    n_rec = n_steps // every + 1 if every > 0 else 0
    n = config.n_links
    rec_rho = np.empty((n_rec, n))
    rec_v = np.empty((n_rec, n))
    rec_f = np.empty((n_rec, n))
    det_f = np.empty(n_steps)
    det_v = np.empty(n_steps)
    det_rho = np.empty(n_steps)
    close_exponent = 1.0 if config.iidm_close_exponent == "one" else config.delta1
    red0 = -1 if config.red_light_link is None else config.red_light_link - 1
    inflow = -1.0 if config.inflow_vps is None else config.inflow_vps
    totals = _run(
        rho,
        v,
        n_steps,
        config.dt_s,
        config.dx_m,
        config.length_m,
        config.g_min_m,
        config.v_max_mps,
        config.a_max_mps2,
        config.b_mps2,
        config.tau_s,
        config.delta1,
        config.delta2,
        config.alpha1_per_s,
        config.alpha2_per_s2,
        MODEL_CODES[config.model],
        config.flux == "supply_limited",
        config.wave_speed_mps,
        config.gap_mode == "mean_next",
        close_exponent,
        CONVECTION_CODES[config.convection],
        red0,
        config.red_light_leader == "blocking",
        inflow,
        config.signal_link - 1,
        every,
        rec_rho,
        rec_v,
        rec_f,
        det_f,
        det_v,
        det_rho,
    )
    return Trajectory(
        t_rec_s=np.arange(n_rec, dtype=np.float64) * every * config.dt_s,
        rho_rec=rec_rho,
        v_rec=rec_v,
        f_rec=rec_f,
        det_f=det_f,
        det_v=det_v,
        det_rho=det_rho,
        rho_initial=rho_start,
        rho_final=rho,
        v_final=v,
        inflow_veh=float(totals[0]),
        outflow_veh=float(totals[1]),
        rho_max=float(totals[2]),
        rho_min=float(totals[3]),
    )


@njit(cache=True)
def _run(
    rho,
    v,
    n_steps,
    dt,
    dx,
    length,
    g_min,
    v_max,
    a_max,
    b,
    tau,
    delta1,
    delta2,
    alpha1,
    alpha2,
    model,
    supply_limited,
    wave_speed,
    mean_next,
    close_exponent,
    convection,
    red0,
    red_blocking,
    inflow,
    sig,
    record_every,
    rec_rho,
    rec_v,
    rec_f,
    det_f,
    det_v,
    det_rho,
):  # pragma: no cover - compiled; covered through integrate()
    n = rho.size
    inf = np.inf
    rho_jam = 1.0 / (g_min + length)
    two_sqrt_ab = 2.0 * np.sqrt(a_max * b)
    b_tau_sq = (b * tau) * (b * tau)
    gap = np.empty(n + 1)
    flux = np.empty(n + 1)
    accel = np.empty(n)
    v_new = np.empty(n)
    inflow_veh = 0.0
    outflow_veh = 0.0
    rho_max = -inf
    rho_min = inf
    k = dt / dx
    rec = 0
    for step in range(n_steps + 1):
        for i in range(n):
            r = rho[i]
            rho_max = max(rho_max, r)
            rho_min = min(rho_min, r)
            gap[i] = 1.0 / r - length if r > 0.0 else inf
        gap[n] = inf
        # accelerations a_i from the state at t
        for i in range(n):
            if i == red0 and red_blocking:
                v_lead = 0.0
                g_lead = g_min
            elif i == n - 1:
                v_lead = v_max
                g_lead = inf
            else:
                v_lead = v[i + 1]
                g_lead = gap[i + 1]
            g = gap[i]
            if mean_next:
                g = 0.5 * (g + g_lead)
            vi = v[i]
            free = g == inf
            if model == 0:  # Gipps, eq. macro_gipps
                a = min(a_max, (v_max - vi) / dt)
                if not free:
                    rad = b_tau_sq + v_lead * v_lead + 2.0 * b * (g - g_min)
                    a = min(a, (-vi - b * tau + np.sqrt(max(rad, 0.0))) / dt)
            elif model == 1:  # IIDM, eqs. macro_iidm0 .. macro_iidm_desired_gap
                a_star = a_max * (1.0 - (vi / v_max) ** delta2)
                if free:
                    a = a_star
                else:
                    g_d = g_min + max(0.0, vi * tau + vi * (vi - v_lead) / two_sqrt_ab)
                    z = g_d / max(g, GAP_FLOOR_M)
                    if z >= 1.0:
                        a = a_max * (1.0 - z**close_exponent)
                    elif a_star <= 0.0:
                        a = 0.0
                    else:
                        a = a_star * (1.0 - z ** (delta1 * a_max / a_star))
            else:  # Helly, eq. macro_helly
                a = min(a_max, (v_max - vi) / dt)
                if not free:
                    a = min(a, alpha1 * (v_lead - vi) + alpha2 * (g - g_min - vi * tau))
            accel[i] = max(a, ACCEL_FLOOR_MPS2)
        # fluxes: flux[j] crosses the upstream end of array link j; flux[n] leaves link N
        d0 = inflow if inflow >= 0.0 else rho_jam * v[0]
        if supply_limited:
            d0 = min(d0, wave_speed * max(rho_jam - rho[0], 0.0))
        flux[0] = d0
        for j in range(1, n):
            d = rho[j - 1] * v[j - 1]
            if supply_limited:
                d = min(d, wave_speed * max(rho_jam - rho[j], 0.0))
            flux[j] = d
        flux[n] = rho[n - 1] * v[n - 1]
        if red0 >= 0:
            flux[red0 + 1] = 0.0
        if record_every > 0 and step % record_every == 0:
            for i in range(n):
                rec_rho[rec, i] = rho[i]
                rec_v[rec, i] = v[i]
                rec_f[rec, i] = flux[i + 1]
            rec += 1
        if step == n_steps:
            break
        det_f[step] = flux[sig]
        det_v[step] = v[sig - 1]
        det_rho[step] = rho[sig - 1]
        inflow_veh += flux[0] * dt
        outflow_veh += flux[n] * dt
        # synchronous update
        for i in range(n):
            vi = v[i]
            if convection == 0:
                v_up = v[i - 1] if i > 0 else vi
                conv = vi * (vi - v_up) / dx
            elif convection == 1:
                if i == red0 and red_blocking:
                    v_dn = 0.0
                elif i == n - 1:
                    v_dn = v_max
                else:
                    v_dn = v[i + 1]
                conv = vi * (vi - v_dn) / dx
            else:
                conv = 0.0
            v_new[i] = min(max(vi + dt * (accel[i] - conv), 0.0), v_max)
        for i in range(n):
            rho[i] = rho[i] + k * (flux[i] - flux[i + 1])
            v[i] = v_new[i]
    return np.array([inflow_veh, outflow_veh, rho_max, rho_min])
