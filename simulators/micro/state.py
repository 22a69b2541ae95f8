"""State shared by both engines: the initial queue and the output containers.

``engine`` (numpy reference) and ``kernel`` (numba) both import this module and neither
imports the other at module level (``engine.run_batch`` imports ``kernel`` lazily, so that
importing the package does not load numba). The initial state is built here once for both,
so the two engines start from identical arrays; tests may also build an
:class:`InitialState` by hand (any positions and speeds, a gap of 0 included) and pass it
to either engine.

Placement conventions are those of ``engine`` (its module docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
    return VehicleArrays(tau=tau, g_min=g_min, cacc_follow=cacc_follow)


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
