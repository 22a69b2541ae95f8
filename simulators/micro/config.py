"""Validated, frozen configuration of the car-following experiments (paper sections 2 and 4).

Defaults are the paper's Tables 1, 2 and 5. Every choice the paper leaves open is a
field here, recorded in each run's ``config_json``:

- ``iidm_free_exponent``: the exponent of g_d/g in IIDM's free branch (gap larger than
  desired) is ``delta1 * a_max / a*`` as printed (NOTES.md: the authors' last commit
  changed it to ``delta2 * a_max / a*``, which breaks 5 of the 6 IIDM cells of Table 3).
- ``head_leader_gap_m``: the free-road head's leader is "infinitely far". ``None`` (the
  default) makes its gap +inf, so every interaction term vanishes exactly (Gipps and
  Helly then give a_max, IIDM gives a*). A number puts a virtual leader that far ahead,
  moving at v_max.
- ``no_creep``: a standing vehicle behind a standing leader keeps a = 0 (paper
  principle 9); the head is exempt because it has no real leader (NOTES.md).
- ``cah_enabled`` / ``cacc_coolness``: the CACC model blends IIDM with the
  constant-acceleration heuristic; the paper uses coolness c = 1, Treiber & Kesting
  0.99, the authors' code switched the blend off (``and False``).
- ``cah_leader_accel``: CAH needs the leader's acceleration. Every vehicle updates
  synchronously from the state at t, so the leader's acceleration that is known at t is
  the one it applied over the previous step (``previous_step``, 0 at t = 0).
"""

from __future__ import annotations

import math
import re
from typing import Literal

from pydantic import Field, field_validator, model_validator

from simulators.common import FrozenConfig

Model = Literal["gipps", "iidm", "helly"]
Experiment = Literal["free_road", "red_light"]
Kind = Literal["acc", "cacc"]
Placement = Literal["pattern", "random", "shuffle", "head", "tail", "interleave"]

PATTERN_RE = re.compile(r"^[OAC]+$")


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
    duration_s: float = Field(60.0, gt=0, le=36000, description="simulated time after green, s")
    signal_distance_m: float = Field(
        300.0, gt=0, le=100000, description="red_light: first to second signal, m"
    )
    detectors_m: tuple[float, ...] = Field(
        (0.0,), min_length=1, description="detector positions, m (first signal at 0)"
    )
    count_window_start_s: float = Field(0.0, ge=0, description="counting window start, s")
    count_window_s: float = Field(60.0, gt=0, description="counting window length, s")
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
