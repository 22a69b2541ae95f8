"""``build_scenario(config)``: the :class:`~simulators.sumo.scenario.Scenario` of a config,
built by the module of its kind (generated arterial, scenario directory, ``.sumocfg``)."""

from __future__ import annotations

from simulators.sumo import arterial, directory, sumocfg
from simulators.sumo.config import SumoConfig
from simulators.sumo.inputs import is_sumocfg_path
from simulators.sumo.scenario import Scenario


def is_sumocfg(config: SumoConfig) -> bool:
    """Whether the scenario is a SUMO ``.sumocfg`` file (else the arterial or a directory)."""
    return is_sumocfg_path(config.scenario)


def build_scenario(config: SumoConfig, seed: int | None = None) -> Scenario:
    """Build (or load from cache) the scenario of ``config`` for one seed."""
    s = config.seed if seed is None else seed
    if config.scenario == "arterial":
        return arterial.build(config, s)
    if is_sumocfg(config):
        return sumocfg.build(config, s)
    return directory.build(config, s)
