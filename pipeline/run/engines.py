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
    "scenario_link_sets",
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


def scenario_link_sets(scenario: str) -> tuple[str, ...]:
    """The names of the platoon link sets (``base``, ``extra``) a SUMO scenario declares, read
    the way the simulator reads them (nothing is built or run): a directory's
    ``acclab.json``, else the authors' North Bethesda network (``moco.net.xml``: the links
    of its SOURCE.md); a ``.sumocfg``'s sidecar ``acclab.json``. The generated arterial has
    both. An unreadable scenario declares none (its runs report why)."""
    from pathlib import Path

    from simulators.sumo.errors import ScenarioError
    from simulators.sumo.inputs import directory_files
    from simulators.sumo.scenario import read_meta
    from simulators.sumo.sumocfg_options import meta_file

    if scenario == "arterial":
        return ("base", "extra")
    path = Path(scenario).expanduser()
    try:
        if path.suffix == ".sumocfg":
            meta = meta_file(path)
            return tuple(sorted(read_meta(meta)[1])) if meta is not None else ()
        if (path / "acclab.json").exists():
            return tuple(sorted(read_meta(path / "acclab.json")[1]))
        net_file = directory_files(path)[0]
    except ScenarioError:
        return ()
    return ("base", "extra") if net_file.name == "moco.net.xml" else ()
