"""SUMO simulator: the paper's sections 5-6 (signalized arterial, platoon manager), libsumo.

Public interface: :class:`SumoConfig`, :func:`simulate`, :class:`ScenarioError`, and
:func:`build_scenario` (build or load the network and demand without running).
"""

from simulators.sumo.build import build_scenario
from simulators.sumo.classes import equipped_draw, vehicle_classes
from simulators.sumo.config import ArterialConfig, SumoConfig, VehicleTypeParams
from simulators.sumo.errors import ScenarioError
from simulators.sumo.run import simulate
from simulators.sumo.scenario import Scenario

__all__ = [
    "ArterialConfig",
    "Scenario",
    "ScenarioError",
    "SumoConfig",
    "VehicleTypeParams",
    "build_scenario",
    "equipped_draw",
    "simulate",
    "vehicle_classes",
]
