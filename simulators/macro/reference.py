"""A plain numpy transcription of the macro step, vectorized over links.

It is not used by ``simulate``: it is the test oracle of the compiled loop in
``kernel.py`` (same equations written a second way, whole arrays at a time) and the
baseline of ``benchmarks/macro.py`` (the loop is much faster). It returns the final
state and the flux history across x = 0, nothing else.
"""

from __future__ import annotations

import numpy as np

from simulators.macro.config import MacroConfig
from simulators.macro.kernel import ACCEL_FLOOR_MPS2, GAP_FLOOR_M, initial_state


def accelerations(config: MacroConfig, rho: np.ndarray, v: np.ndarray) -> np.ndarray:
    """a_i of every link from the state (rho, V), eqs. macro_gipps / macro_iidm0 / macro_helly."""
    c = config
    n = c.n_links
    with np.errstate(divide="ignore"):
        gap = np.where(rho > 0, 1.0 / np.where(rho > 0, rho, 1.0) - c.length_m, np.inf)
    v_lead = np.append(v[1:], c.v_max_mps)
    g_lead = np.append(gap[1:], np.inf)
    if c.red_light_link is not None and c.red_light_leader == "blocking":
        v_lead[c.red_light_link - 1] = 0.0
        g_lead[c.red_light_link - 1] = c.g_min_m
    g = 0.5 * (gap + g_lead) if c.gap_mode == "mean_next" else gap
    free = np.isinf(g)
    g_fin = np.where(free, 0.0, g)
    cap = np.minimum(c.a_max_mps2, (c.v_max_mps - v) / c.dt_s)
    if c.model == "gipps":
        rad = (c.b_mps2 * c.tau_s) ** 2 + v_lead**2 + 2 * c.b_mps2 * (g_fin - c.g_min_m)
        safe = (-v - c.b_mps2 * c.tau_s + np.sqrt(np.maximum(rad, 0.0))) / c.dt_s
        a = np.where(free, cap, np.minimum(cap, safe))
    elif c.model == "helly":
        term = c.alpha1_per_s * (v_lead - v) + c.alpha2_per_s2 * (g_fin - c.g_min_m - v * c.tau_s)
        a = np.where(free, cap, np.minimum(cap, term))
    else:
        a_star = c.a_max_mps2 * (1 - (v / c.v_max_mps) ** c.delta2)
        g_d = c.g_min_m + np.maximum(
            0.0, v * c.tau_s + v * (v - v_lead) / (2 * np.sqrt(c.a_max_mps2 * c.b_mps2))
        )
        z = np.where(free, 0.0, g_d / np.maximum(g_fin, GAP_FLOOR_M))
        e_close = 1.0 if c.iidm_close_exponent == "one" else c.delta1
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            close = c.a_max_mps2 * (1 - z**e_close)
            e_free = c.delta1 * c.a_max_mps2 / np.where(a_star > 0, a_star, 1.0)
            far = np.where(a_star > 0, a_star * (1 - z**e_free), 0.0)
        a = np.where(free, a_star, np.where(z >= 1, close, far))
    assert a.shape == (n,)
    return np.maximum(a, ACCEL_FLOOR_MPS2)


def fluxes(config: MacroConfig, rho: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Boundary fluxes f_0 .. f_N (veh/s): f_i leaves link i (eq. macro_rho)."""
    c = config
    rho_jam = c.rho_jam_vpm
    f0 = rho_jam * v[0] if c.inflow_vps is None else c.inflow_vps
    demand = np.concatenate(([f0], rho * v))
    if c.flux == "supply_limited":
        supply = c.wave_speed_mps * np.maximum(rho_jam - rho, 0.0)
        demand[:-1] = np.minimum(demand[:-1], supply)
    if c.red_light_link is not None:
        demand[c.red_light_link] = 0.0
    return demand


def step(config: MacroConfig, rho: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One synchronous update (eqs. macro_rho and macro_speed); returns new arrays."""
    c = config
    a = accelerations(c, rho, v)
    f = fluxes(c, rho, v)
    if c.convection == "upwind":
        conv = v * (v - np.concatenate((v[:1], v[:-1]))) / c.dx_m
    elif c.convection == "downwind":
        v_dn = np.append(v[1:], c.v_max_mps)
        if c.red_light_link is not None and c.red_light_leader == "blocking":
            v_dn[c.red_light_link - 1] = 0.0
        conv = v * (v - v_dn) / c.dx_m
    else:
        conv = np.zeros_like(v)
    v_new = np.clip(v + c.dt_s * (a - conv), 0.0, c.v_max_mps)
    rho_new = rho + c.dt_s / c.dx_m * (f[:-1] - f[1:])
    return rho_new, v_new


def run(config: MacroConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Final (rho, V) and the flux across x = 0 at every step, from the paper's start."""
    rho, v = initial_state(config)
    det = np.empty(config.n_steps)
    for n in range(config.n_steps):
        det[n] = fluxes(config, rho, v)[config.signal_link - 1]
        rho, v = step(config, rho, v)
    return rho, v, det
