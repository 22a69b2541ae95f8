"""Run simulations and store them (stage ``pipeline.run``, the only one that imports simulators).

``build_config`` turns CLI flags and an optional TOML file into a validated, frozen config
(any validation error becomes one AcclabError line); ``ensure_batch`` simulates it and writes
the batch atomically, or answers from the store when that exact config is already there.
"""

from __future__ import annotations

import importlib
import math
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from eventlog.identity import FrozenConfig
from eventlog.schema import SimulationResult
from pipeline.errors import AcclabError, one_line
from pipeline.store import store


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
    """Defaults < TOML file < flags (flags left at None are not applied); a dotted name
    (``acc.tau_s``) sets one sub-field (``pipeline.run.assignments.nest_dotted``)."""
    from pipeline.run.assignments import nest_dotted

    values = read_toml(config_file)
    values.update({k: v for k, v in overrides.items() if v is not None})
    cls = config_class(simulator)
    values = nest_dotted(values, cls)
    try:
        return cls.model_validate(values)
    except ValidationError as exc:
        raise AcclabError(one_line(exc)) from None
    except ValueError as exc:
        raise AcclabError(one_line(exc)) from None


# Step length above which models designed for fine steps are flagged (s). ACC/CACC
# controllers and the IDM family (IDM, IIDM, EIDM, the CACC blend built on IIDM) are
# formulated in continuous time and are usually run at 0.1 s or finer; the paper uses 0.05 s.
MAX_FINE_STEP_S = 0.1
# Models that need the fine step even when no vehicle is equipped (lower-case names).
FINE_STEP_MODELS = frozenset({"idm", "iidm", "eidm", "acc", "cacc", "cacc_blend"})


def step_length_warning(model: str, dt_s: float, has_equipped: bool) -> str | None:
    """A warning when the step is too coarse for the models of a run, else None.

    ACC/CACC controllers and the IDM family (IDM, IIDM, EIDM and the CACC blend, which is
    built on IIDM) are continuous-time models, designed and calibrated for steps of at most
    about 0.1 s (Treiber & Kesting; SUMO's own ACC/CACC models warn above 0.1 s); the paper
    runs the micro experiments at 0.05 s and SUMO at 0.1 s. Gipps and Helly without equipped
    vehicles are discrete-time models whose step is part of the model, so they get no
    warning. ``model`` is matched case-insensitively; a run with ACC/CACC vehicles is flagged
    whatever its model.
    """
    if not math.isfinite(dt_s) or dt_s <= 0:
        raise ValueError(f"dt_s must be a positive number of seconds, got {dt_s!r}")
    fine_model = model.strip().lower() in FINE_STEP_MODELS
    if dt_s <= MAX_FINE_STEP_S + 1e-9 or not (fine_model or has_equipped):
        return None
    why = []
    if fine_model:
        why.append(f"model {model!r} (IDM family / ACC-CACC)")
    if has_equipped:
        why.append("ACC/CACC vehicles")
    verb = "are" if has_equipped or len(why) > 1 else "is"
    return (
        f"step length {dt_s:g} s is coarser than the {MAX_FINE_STEP_S:g} s that "
        f"{' and '.join(why)} {verb} designed for; results may depend on the step"
    )


def step_warnings(simulator: str, config: FrozenConfig) -> list[str]:
    """The step-length guard: a step too coarse for the models of the run (recorded, not fatal)."""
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


def ensure_batch(
    data_dir: Path, simulator: str, config: FrozenConfig, *, sweep_id: str | None = None
) -> store.BatchInfo:
    """The batch of ``config`` in the store: the stored one, or simulated and stored now
    (the name says what the call guarantees; the micro engine's ``run_batch`` simulates only)."""
    batch_id = batch_id_for(simulator, config)
    found = store.existing_batch(data_dir, batch_id)
    if found is not None:
        return found
    store.require_writable(data_dir)  # before the work: a read-only store answers cached only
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
        warnings=[*step_warnings(simulator, config), *result.warnings],
    )
