"""The few simulator names the stages above ``pipeline.run`` need, re-exported from here.

Only ``pipeline.run`` imports ``simulators`` (tests/test_layout.py), so the CLI and the
study definitions reach them through this module: the simulator names, their config
classes (``config_class``: the fields, types, choices and defaults ``--help`` lists, and
the micro config), the macro model's paper-literal parameter set, the SUMO run module
(whose ``PROGRESS`` hook the CLI sets for its progress bar) and SUMO's bottleneck rule for
choosing platoon links on an external scenario. Imports are lazy where the callers' were
(SUMO and sumolib are slow to import); callers import this module where they need it.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

from pipeline.run.runner import SIMULATORS, config_class
from simulators.micro.config import MicroConfig

__all__ = [
    "SIMULATOR_NAMES",
    "MicroConfig",
    "config_class",
    "paper_literal",
    "select_platoon_links",
    "sumo_run_module",
]

# The simulators the CLI can run (``pipeline.run.runner.SIMULATORS``, the one list).
SIMULATOR_NAMES: tuple[str, ...] = tuple(SIMULATORS)


def paper_literal() -> dict[str, Any]:
    """The macro parameters as printed in the paper (``simulators.macro.config``)."""
    from simulators.macro.config import PAPER_LITERAL

    return dict(PAPER_LITERAL)


def sumo_run_module() -> ModuleType:
    """``simulators.sumo.run``, whose module attribute ``PROGRESS`` takes a callback."""
    from simulators.sumo import run

    return run


def select_platoon_links(rows: list[dict[str, Any]]) -> tuple[str, ...]:
    """The approach edges of the most saturated signal (``simulators.sumo.sumocfg``)."""
    from simulators.sumo.sumocfg import select_platoon_links as select

    return select(rows)
