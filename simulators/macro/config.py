"""Validated, frozen configuration of the macroscopic model (paper section 3).

Defaults are the paper's Tables 1, 2 and 4 (l = 5 m, dt = 0.05 s, v_max = 20 m/s,
a_max = 1.5 m/s^2, b = 2 m/s^2, g_min = 4 m, tau = 2.05 s, delta1 = 8, delta2 = 4,
alpha1 = 0.5, alpha2 = 0.25, Delta x = 5 m) and its experiment: 240 links, the first
signal at the upstream end of link 50, links 1..49 at jam density, links 50..240 empty,
every speed 0, and for ``red_light`` no outflow from link 110 (f_110 = 0).

The equations as printed do not run well (pipeline/errata.md, "Macroscopic model"); each
problem is a field here, recorded in every run's ``config_json``. The defaults are the
variant that runs well (docs/macro.md says why); ``MacroConfig.paper_literal()``
gives the paper's equations as printed.

- ``flux``: ``"paper"`` is f_i = rho_i V_i with no supply limit (eq. macro_rho): the
  density in front of the red light climbs far above rho_J. ``"supply_limited"``
  (default) is the cell-transmission rule f_i = min(D_i, S_{i+1}) with demand
  D_i = rho_i V_i and supply S = w (rho_J - rho), w = (g_min + l) / tau by default: the
  congested branch of the models' own equilibrium flow (1 - rho/rho_J) / tau, so a
  uniform congested equilibrium has D = S and is not disturbed. It keeps
  0 <= rho <= rho_J and conserves vehicles exactly (the authors' code clips rho at
  rho_J instead, which loses vehicles).
- ``gap_mode``: ``"own"`` is the paper's g_i = 1/rho_i - l. With it IIDM never leaves a
  jam (a = 0 at V = 0, g = g_min). ``"mean_next"`` (default, as the authors' code)
  uses (g_i + g_{i+1}) / 2, the mean of the link's gap and its leader link's gap.
- ``iidm_close_exponent``: the exponent of g_d/g in the too-close IIDM branch is 1 in
  the macro equation as printed (``"one"``) and delta1 in the micro IIDM it is derived
  from (``"delta1"``, default, as the authors' code).
- ``convection``: the convective term of the speed equation. ``"upwind"`` (default, as
  printed) is -V_i (V_i - V_{i-1}) / dx with V_0 = V_1, the consistent upwind
  difference of V_t + V V_x = a for V >= 0. ``"downwind"`` is the authors' code,
  -V_i (V_i - V_{i+1}) / dx with V_{N+1} = v_max. ``"none"`` drops the term.
- ``red_light_leader``: what the red-light link sees ahead of it. The paper only says
  f_110 = 0 (``"road"``: link 111, whatever it holds, is its leader). ``"blocking"``
  (default) is the macro counterpart of the micro model's blocking vehicle: a standing
  (V = 0), jammed (g = g_min) leader, so the queue in front of the light stands still.
- ``inflow_vps``: f_0. ``None`` (default) is an endless queue upstream: a ghost link 0
  at jam density moving at V_0 = V_1 (the paper's boundary speed), so f_0 = rho_J V_1
  (limited by link 1's supply in the supply-limited variant). The micro queue it is
  compared with is long enough never to run out within the minute.
- ``detector_convention``: the detector at the first signal (x = 0) emits one event
  each time the cumulative count N(t) (the integral of the flux across x = 0) passes a
  mark. ``"front"`` (default): vehicle j (veh_id j, 0 = the head) passes at N = j, the
  moment its front would pass in the continuum (vehicle j owns the space from its front
  back to the next front, so j vehicles' worth of space is past when its front
  crosses), as the micro detector counts fronts. ``"rear"``: at N = j + 1.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from eventlog.identity import FrozenConfig

Model = Literal["gipps", "iidm", "helly"]
Experiment = Literal["free_road", "red_light"]
Flux = Literal["paper", "supply_limited"]
GapMode = Literal["own", "mean_next"]
CloseExponent = Literal["one", "delta1"]
Convection = Literal["upwind", "downwind", "none"]
RedLightLeader = Literal["blocking", "road"]
DetectorConvention = Literal["front", "rear"]

#: the paper's red-light link (300 m downstream of the first signal at link 50)
PAPER_RED_LIGHT_LINK = 110

#: the equations exactly as printed (flux, gap, exponent, upwind direction, red light)
PAPER_LITERAL: dict[str, Any] = {
    "flux": "paper",
    "gap_mode": "own",
    "iidm_close_exponent": "one",
    "convection": "upwind",
    "red_light_leader": "road",
}


class MacroConfig(FrozenConfig):
    """One run of the macroscopic model (paper section 3); ``replicates`` repeat it."""

    model: Model = Field("iidm", description="car-following model that gives a_i")
    experiment: Experiment = Field("red_light", description="free_road or red_light")

    # road and time (paper Table 4 and the section 3 experiment)
    n_links: int = Field(240, ge=3, le=1_000_000, description="number of links N")
    dx_m: float = Field(5.0, gt=0, le=1000, description="link length Delta x, m")
    dt_s: float = Field(0.05, gt=0, le=1.0, description="time step, s")
    duration_s: float = Field(60.0, gt=0, le=36000, description="simulated time, s")
    signal_link: int = Field(
        50,
        ge=2,
        description="1-based link whose upstream end is the first signal (x = 0); "
        "links 1 .. signal_link-1 start at jam density, the others empty",
    )
    red_light_link: int | None = Field(
        None,
        description="1-based link with no outflow (f = 0) in red_light; None for "
        f"free_road; red_light defaults to {PAPER_RED_LIGHT_LINK}",
    )

    # vehicles (paper Tables 1 and 2)
    length_m: float = Field(5.0, gt=0, le=30, description="vehicle length l, m")
    v_max_mps: float = Field(20.0, gt=0, le=70, description="maximal speed, m/s")
    a_max_mps2: float = Field(1.5, gt=0, le=10, description="maximal acceleration, m/s^2")
    b_mps2: float = Field(2.0, gt=0, le=10, description="desired deceleration b, m/s^2")
    g_min_m: float = Field(4.0, gt=0, le=50, description="minimal gap g_min, m")
    tau_s: float = Field(2.05, gt=0, le=10, description="reaction time tau, s")
    delta1: float = Field(8.0, gt=0, le=50, description="IIDM gap exponent")
    delta2: float = Field(4.0, gt=0, le=50, description="IIDM free-acceleration exponent")
    alpha1_per_s: float = Field(0.5, gt=0, le=10, description="Helly speed-difference gain, 1/s")
    alpha2_per_s2: float = Field(0.25, gt=0, le=10, description="Helly gap gain, 1/s^2")

    # boundary
    inflow_vps: float | None = Field(
        None, ge=0, description="f_0, veh/s; None = endless jammed queue upstream"
    )

    # the ambiguities (module docstring)
    flux: Flux = "supply_limited"
    supply_wave_speed_mps: float | None = Field(
        None, gt=0, description="w of the supply w (rho_J - rho), m/s; None = (g_min + l)/tau"
    )
    gap_mode: GapMode = "mean_next"
    iidm_close_exponent: CloseExponent = "delta1"
    convection: Convection = "upwind"
    red_light_leader: RedLightLeader = "blocking"
    detector_convention: DetectorConvention = "front"

    # counting window (the throughput query reads it from the runs table)
    count_window_start_s: float = Field(0.0, ge=0, description="counting window start, s")
    count_window_s: float = Field(60.0, gt=0, description="counting window length, s")

    # logging and batch
    record_every: int = Field(
        10, ge=0, description="steps between recorded link rows; 0 = no links log"
    )
    seed: int = Field(0, ge=0, le=2**63 - 1, description="unused (deterministic), recorded")
    replicates: int = Field(1, ge=1, le=100000, description="identical repeats in the batch")

    @model_validator(mode="before")
    @classmethod
    def _default_red_light_link(cls, data: Any) -> Any:
        if isinstance(data, dict):
            experiment = data.get("experiment", "red_light")
            if experiment == "red_light" and data.get("red_light_link") is None:
                data = {**data, "red_light_link": PAPER_RED_LIGHT_LINK}
        return data

    @model_validator(mode="after")
    def _consistent(self) -> MacroConfig:
        if self.signal_link > self.n_links:
            raise ValueError(f"signal_link {self.signal_link} is beyond n_links {self.n_links}")
        if self.experiment == "free_road" and self.red_light_link is not None:
            raise ValueError("free_road has no red light: leave red_light_link unset")
        if self.red_light_link is not None and not (
            self.signal_link <= self.red_light_link <= self.n_links
        ):
            raise ValueError(
                f"red_light_link {self.red_light_link} must lie in "
                f"[signal_link={self.signal_link}, n_links={self.n_links}]"
            )
        courant = self.v_max_mps * self.dt_s / self.dx_m
        if courant > 1.0:
            raise ValueError(
                f"CFL: v_max dt / dx = {courant:.3g} > 1; shorten dt_s or lengthen dx_m"
            )
        if self.flux == "supply_limited" and self.wave_speed_mps * self.dt_s / self.dx_m > 1.0:
            raise ValueError("CFL: supply wave speed w dt / dx > 1; shorten dt_s")
        if self.n_steps < 1:
            raise ValueError("duration_s must be at least one step")
        return self

    @classmethod
    def paper_literal(cls, **overrides: Any) -> MacroConfig:
        """The equations as printed: unlimited flux, own gap, exponent 1, upwind, f_110 = 0."""
        return cls(**{**PAPER_LITERAL, **overrides})

    @property
    def n_steps(self) -> int:
        return round(self.duration_s / self.dt_s)

    @property
    def rho_jam_vpm(self) -> float:
        """Jam density rho_J = 1 / (g_min + l), veh/m."""
        return 1.0 / (self.g_min_m + self.length_m)

    @property
    def wave_speed_mps(self) -> float:
        """w of the supply function: the configured one or (g_min + l) / tau."""
        if self.supply_wave_speed_mps is not None:
            return self.supply_wave_speed_mps
        return (self.g_min_m + self.length_m) / self.tau_s

    def link_x_m(self, link: int) -> float:
        """Upstream end of 1-based ``link``, m from the first signal."""
        return (link - self.signal_link) * self.dx_m
