"""Run simulations and store them: the only pipeline module that imports simulators.

``build_config`` turns CLI flags and an optional TOML file into a validated, frozen config
(any validation error becomes one AcclabError line); ``run_batch`` simulates it and writes
the batch atomically, or answers from the store when that exact config is already there.
"""

from __future__ import annotations

import importlib
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from pipeline import store
from pipeline.errors import AcclabError, one_line
from simulators.common import FrozenConfig
from simulators.schema import SimulationResult


@dataclass(frozen=True)
class Simulator:
    name: str
    module: str  # exports <config_class> and simulate

    config_class_name: str

    def load(self) -> tuple[type[FrozenConfig], Callable[[Any], SimulationResult]]:
        mod = importlib.import_module(self.module)
        return getattr(mod, self.config_class_name), mod.simulate


SIMULATORS = {
    "micro": Simulator("micro", "simulators.micro", "MicroConfig"),
    "macro": Simulator("macro", "simulators.macro", "MacroConfig"),
    "sumo": Simulator("sumo", "simulators.sumo", "SumoConfig"),
}


def config_class(simulator: str) -> type[FrozenConfig]:
    if simulator not in SIMULATORS:
        raise AcclabError(f"unknown simulator {simulator!r} (known: {', '.join(SIMULATORS)})")
    return SIMULATORS[simulator].load()[0]


def read_toml(path: Path | None) -> dict[str, Any]:
    if path is None:
        return {}
    if not path.is_file():
        raise AcclabError(f"config file {path} does not exist")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise AcclabError(f"config file {path}: {exc}") from None


def build_config(
    simulator: str, overrides: dict[str, Any], config_file: Path | None = None
) -> FrozenConfig:
    """Defaults < TOML file < flags (flags left at None are not applied)."""
    values = read_toml(config_file)
    values.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return config_class(simulator).model_validate(values)
    except ValidationError as exc:
        raise AcclabError(one_line(exc)) from None
    except ValueError as exc:
        raise AcclabError(one_line(exc)) from None


def step_warnings(simulator: str, config: FrozenConfig) -> list[str]:
    """Issue 7's guard: a step too coarse for the models of the run (recorded, not fatal)."""
    from pipeline.analytics import step_length_warning

    if simulator == "micro":
        equipped = config.share > 0 or bool(config.pattern and set(config.pattern) - {"O"})
        found = step_length_warning(config.model, config.dt_s, equipped)
    elif simulator == "macro":
        found = step_length_warning(config.model, config.dt_s, False)
    elif simulator == "sumo":
        found = step_length_warning(config.car_follow_model, config.step_length_s, config.share > 0)
    else:
        found = None
    return [found] if found else []


def batch_id_for(simulator: str, config: FrozenConfig) -> str:
    """``<simulator>-<identity digest>``: config, simulator code, engine and input files."""
    return f"{simulator}-{config.identity_digest()}"


def case_id_for(simulator: str, config: FrozenConfig) -> str:
    """The batch identity without the seed: batches of one case differ only in seed."""
    return f"{simulator}-{config.case_digest()}"


def run_batch(
    data_dir: Path, simulator: str, config: FrozenConfig, *, sweep_id: str | None = None
) -> store.BatchInfo:
    """Simulate ``config`` and store it as one batch (or return the stored batch)."""
    batch_id = batch_id_for(simulator, config)
    found = store.existing_batch(data_dir, batch_id)
    if found is not None:
        return found
    simulate = SIMULATORS[simulator].load()[1]
    started = time.perf_counter()
    try:
        result = simulate(config)
    except ValueError as exc:  # scenario errors of the simulators are ValueErrors
        raise AcclabError(one_line(exc)) from None
    simulate_s = time.perf_counter() - started
    return store.write_batch(
        data_dir,
        batch_id,
        result,
        simulator=simulator,
        config=config.model_dump(mode="json"),
        identity=config.identity(),
        case_id=case_id_for(simulator, config),
        seed=int(getattr(config, "seed", 0)),
        sweep_id=sweep_id,
        simulate_s=simulate_s,
        warnings=step_warnings(simulator, config),
    )
