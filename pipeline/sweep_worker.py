"""Imported once by the sweep's fork server: loads what every worker needs, then forks.

Workers are forked from a fresh server process rather than from the caller, which may
hold DuckDB threads or a finished libsumo simulation (forking those is unsafe: a SUMO
sweep started from a process that had already run SUMO crashed its workers). Importing
this module loads the simulators and the compiled micro kernel, so that forked workers
start in milliseconds with the kernel in memory.
"""

from __future__ import annotations

import pipeline.runner  # noqa: F401  (the task's module)
import simulators.macro
import simulators.micro
import simulators.sumo


def _warm_micro_kernel() -> None:
    simulators.micro.simulate(
        simulators.micro.MicroConfig(n_vehicles=2, duration_s=0.1, record_every=0)
    )


_warm_micro_kernel()
