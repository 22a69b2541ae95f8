"""Validated, frozen configuration of the car-following experiments (paper sections 2 and 4).

Defaults are the paper's Tables 1, 2 and 5. Every choice the paper leaves open is a
field here, recorded in each run's ``config_json``:

- ``iidm_free_exponent``: the exponent of g_d/g in IIDM's free branch (gap larger than
  desired) is ``delta1 * a_max / a*`` as printed (pipeline/errata.md: the authors' last commit
  changed it to ``delta2 * a_max / a*``, which breaks 5 of the 6 IIDM cells of Table 3).
- ``head_leader_gap_m``: the free-road head's leader is "infinitely far". ``None`` (the
  default) makes its gap +inf, so every interaction term vanishes exactly (Gipps and
  Helly then give a_max, IIDM gives a*). A number puts a virtual leader that far ahead,
  moving at v_max.
- ``no_creep``: a standing vehicle behind a standing leader keeps a = 0 (paper
  principle 9); the head is exempt because it has no real leader (pipeline/errata.md).
- ``cah_enabled`` / ``cacc_coolness``: the CACC model blends IIDM with the
  constant-acceleration heuristic; the paper uses coolness c = 1, Treiber & Kesting
  0.99, the authors' code switched the blend off (``and False``).
- ``cah_leader_accel``: CAH needs the leader's acceleration. Every vehicle updates
  synchronously from the state at t, so the leader's acceleration that is known at t is
  the one it applied over the previous step (``previous_step``, 0 at t = 0).

Time grid and counting window (errors, never silent):

- ``duration_s`` must be an integer multiple of ``dt_s`` (within 1e-6 of a step, for
  round-off such as 0.3 / 0.1 = 2.9999999999999996): the engines run
  round(duration_s / dt_s) steps, so any other duration would silently be a different one.
- The counting window [count_window_start_s, count_window_start_s + count_window_s) must
  end at or before ``duration_s`` (1e-9 s of round-off allowed), and start before it: a
  window reaching past the run counts vehicles that were never simulated, and throughput
  per minute would be too low (a 10 s run counted over 60 s read six times too low).
- ``count_window_s`` not given (or null) defaults to min(60, duration_s -
  count_window_start_s): the paper's first minute, or the whole run when it is shorter,
  so ``acclab run micro --duration 10`` counts over 10 s. An explicit window longer than
  the run is an error. The resolved window is what ``config_json`` and the runs table
  record; a 60 s (or longer) run keeps the paper's 60 s window and its digest.
"""

from __future__ import annotations

import math
import re
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from eventlog.identity import FrozenConfig

Model = Literal["gipps", "iidm", "helly"]
Experiment = Literal["free_road", "red_light"]
Kind = Literal["acc", "cacc"]
Placement = Literal["pattern", "random", "shuffle", "head", "tail", "interleave"]

PATTERN_RE = re.compile(r"^[OAC]+$")

DEFAULT_DURATION_S = 60.0
DEFAULT_WINDOW_S = 60.0  # the paper counts vehicles in the first minute of green
STEP_TOLERANCE = 1e-6  # duration_s / dt_s may miss an integer by this many steps
WINDOW_TOLERANCE_S = 1e-9  # round-off allowed when the window ends at duration_s


class VehicleClass(FrozenConfig):
    """Reaction time and minimal gap of one vehicle class (paper Table 5)."""

    tau_s: float = Field(gt=0, le=10, description="reaction time tau, s")
    g_min_m: float = Field(gt=0, le=50, description="minimal gap g_min, m")


class MicroConfig(FrozenConfig):
    """One car-following experiment; ``replicates`` orderings of it form one batch."""

    model: Model = Field("iidm", description="base car-following model")
    experiment: Experiment = Field("red_light", description="free_road or red_light")

    # paper Table 1
    length_m: float = Field(5.0, gt=0, le=30, description="vehicle length l, m")
    dt_s: float = Field(0.05, gt=0, le=1.0, description="time step, s")
    v_max_mps: float = Field(20.0, gt=0, le=70, description="maximal speed, m/s")
    a_max_mps2: float = Field(1.5, gt=0, le=10, description="maximal acceleration, m/s^2")
    b_mps2: float = Field(2.0, gt=0, le=10, description="desired deceleration b, m/s^2")
    # paper Table 2
    delta1: float = Field(8.0, gt=0, le=50, description="IIDM gap exponent")
    delta2: float = Field(4.0, gt=0, le=50, description="IIDM free-acceleration exponent")
    alpha1_per_s: float = Field(0.5, gt=0, le=10, description="Helly speed-difference gain, 1/s")
    alpha2_per_s2: float = Field(0.25, gt=0, le=10, description="Helly gap gain, 1/s^2")
    # paper Table 5
    ordinary: VehicleClass = VehicleClass(tau_s=2.05, g_min_m=4.0)
    acc: VehicleClass = VehicleClass(tau_s=1.1, g_min_m=3.0)
    cacc: VehicleClass = VehicleClass(tau_s=0.8, g_min_m=3.0)

    # geometry and time
    n_vehicles: int = Field(60, ge=1, le=5000, description="vehicles in the initial queue")
    duration_s: float = Field(
        DEFAULT_DURATION_S, gt=0, le=36000, description="simulated time after green, s"
    )
    signal_distance_m: float = Field(
        300.0, gt=0, le=100000, description="red_light: first to second signal, m"
    )
    detectors_m: tuple[float, ...] = Field(
        (0.0,), min_length=1, description="detector positions, m (first signal at 0)"
    )
    count_window_start_s: float = Field(0.0, ge=0, description="counting window start, s")
    count_window_s: float = Field(
        60.0,
        gt=0,
        description="counting window length, s; when not given (or null): "
        "min(60, duration_s - count_window_start_s)",
    )
    initial_speed_mps: float = Field(
        0.0,
        ge=0,
        description="initial speed of every vehicle; gaps start at the equilibrium "
        "gap g_min + v*tau (0 = the standing queue of the paper)",
    )

    # the mix
    kind: Kind = Field("acc", description="kind of the equipped vehicles")
    share: float = Field(0.0, ge=0, le=1, description="share of equipped vehicles")
    placement: Placement = Field("random", description="how equipped vehicles are placed")
    pattern: str | None = Field(
        None, description="explicit queue, head first: O ordinary, A ACC, C CACC; tiled"
    )
    seed: int = Field(0, ge=0, le=2**63 - 1)
    replicates: int = Field(1, ge=1, le=100000, description="orderings in the batch")

    # conventions (see module docstring)
    iidm_free_exponent: Literal["delta1", "delta2"] = "delta1"
    head_leader_gap_m: float | None = Field(None, gt=0)
    no_creep: bool = True
    cah_enabled: bool = True
    cacc_coolness: float = Field(1.0, ge=0, le=1)
    cah_leader_accel: Literal["previous_step"] = "previous_step"

    engine: Literal["numba", "numpy"] = Field(
        "numba",
        description="numba: compiled per-vehicle kernel (fast); numpy: (B x N) array "
        "reference engine. Both give the same results to round-off.",
    )

    # logging
    record_every: int = Field(
        1, ge=0, description="steps between recorded step rows; 0 = no steps log"
    )
    record_quantum: float | None = Field(
        2.0**-20,
        description="recorded x, v, a, gap rounded to multiples of this power of two "
        "(SI units); null keeps every bit. Events are never rounded.",
    )

    @model_validator(mode="before")
    @classmethod
    def _default_window_follows_duration(cls, data: Any) -> Any:
        """A window not given explicitly is the paper's minute, or the run if shorter."""
        if not isinstance(data, dict) or data.get("count_window_s") is not None:
            return data
        try:
            duration = float(data.get("duration_s", DEFAULT_DURATION_S))
            start = float(data.get("count_window_start_s", 0.0))
        except (TypeError, ValueError):
            return data  # the field validators report the bad value
        window = min(DEFAULT_WINDOW_S, duration - start)
        if window > 0.0:
            return {**data, "count_window_s": window}
        return data  # start at or after the end: _time_grid reports it

    @field_validator("record_quantum")
    @classmethod
    def _power_of_two(cls, value: float | None) -> float | None:
        if value is not None and (value <= 0 or math.frexp(value)[0] != 0.5):
            raise ValueError("record_quantum must be a power of two (e.g. 2**-20) or null")
        return value

    @field_validator("pattern")
    @classmethod
    def _pattern_is_oac(cls, value: str | None) -> str | None:
        if value is not None and not PATTERN_RE.match(value):
            raise ValueError(f"pattern {value!r} must be a non-empty string of O, A and C")
        return value

    @field_validator("detectors_m")
    @classmethod
    def _detectors_sorted_unique(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        if len(set(value)) != len(value):
            raise ValueError("detector positions must be distinct")
        return tuple(sorted(value))

    @model_validator(mode="after")
    def _time_grid(self) -> MicroConfig:
        steps = self.duration_s / self.dt_s
        if abs(steps - round(steps)) > STEP_TOLERANCE:
            raise ValueError(
                f"duration_s = {self.duration_s:g} s is not an integer multiple of "
                f"dt_s = {self.dt_s:g} s ({steps:.6g} steps; allowed within "
                f"{STEP_TOLERANCE:g} of a step)"
            )
        start, window = self.count_window_start_s, self.count_window_s
        if start >= self.duration_s:
            raise ValueError(
                f"count_window_start_s = {start:g} s is not before duration_s = "
                f"{self.duration_s:g} s"
            )
        if start + window > self.duration_s + WINDOW_TOLERANCE_S:
            raise ValueError(
                f"counting window ends after the run: count_window_start_s + count_window_s "
                f"= {start:g} + {window:g} = {start + window:g} s > duration_s = "
                f"{self.duration_s:g} s (shorten count_window_s or lengthen duration_s)"
            )
        return self

    @model_validator(mode="after")
    def _consistent(self) -> MicroConfig:
        if self.placement == "pattern" and self.pattern is None:
            raise ValueError("placement 'pattern' needs a pattern (e.g. OAACO)")
        if self.pattern is not None and self.placement != "pattern":
            raise ValueError("a pattern is given: set placement to 'pattern'")
        if self.experiment == "red_light":
            for d in self.detectors_m:
                if d >= self.signal_distance_m:
                    raise ValueError(
                        f"detector at {d} m is not before the second signal "
                        f"({self.signal_distance_m} m)"
                    )
        return self

    @property
    def n_steps(self) -> int:
        return round(self.duration_s / self.dt_s)
