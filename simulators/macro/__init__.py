"""Macroscopic model derived from the car-following models (paper section 3)."""

from simulators.macro import reference
from simulators.macro.config import PAPER_LITERAL, MacroConfig
from simulators.macro.kernel import Trajectory, initial_state, integrate
from simulators.macro.simulate import DETECTOR_SOURCE, detector_crossings, simulate

__all__ = [
    "DETECTOR_SOURCE",
    "PAPER_LITERAL",
    "MacroConfig",
    "Trajectory",
    "detector_crossings",
    "initial_state",
    "integrate",
    "reference",
    "simulate",
]
