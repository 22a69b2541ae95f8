"""Car-following micro model: Gipps, IIDM, Helly, with ACC and CACC (paper sections 2, 4)."""

from simulators.micro.config import MicroConfig, VehicleClass
from simulators.micro.simulate import detector_name, simulate

__all__ = ["MicroConfig", "VehicleClass", "detector_name", "simulate"]
