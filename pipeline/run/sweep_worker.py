"""Imported once by the sweep's fork server: loads what every worker needs, then forks.

Workers are forked from a fresh server process rather than from the caller, which may
hold DuckDB threads or a finished libsumo simulation (forking those is unsafe: a SUMO
sweep started from a process that had already run SUMO crashed its workers). Importing
this module loads the simulators and the compiled micro kernel, so that forked workers
start in milliseconds with the kernel in memory.

:func:`init_worker` runs first in every worker: it ignores SIGINT (Ctrl-C reaches the whole
process group; the sweep's process decides and terminates its workers), asks Linux for
SIGKILL when the worker's parent dies (``prctl(PR_SET_PDEATHSIG)``; the parent is the fork
server, which exits as soon as the sweep's process is gone), and starts a daemon thread
that ends the worker within a second of the sweep's process disappearing (for systems
without prctl, and for a fork server that outlives it).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import threading
import time

import pipeline.run.runner  # noqa: F401  (the task's module)
import simulators.macro
import simulators.micro
import simulators.sumo
from pipeline.store.store import pid_alive

_PR_SET_PDEATHSIG = 1
_POLL_S = 0.5


def _warm_micro_kernel() -> None:
    simulators.micro.simulate(
        simulators.micro.MicroConfig(n_vehicles=2, duration_s=0.1, record_every=0)
    )


def _watch(sweep_pid: int) -> None:
    while True:
        time.sleep(_POLL_S)
        if not pid_alive(sweep_pid):
            os._exit(1)


def init_worker(sweep_pid: int) -> None:
    """Make this worker die with the sweep (see the module docstring)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if not pid_alive(sweep_pid):  # it died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch, args=(sweep_pid,), daemon=True, name="sweep-watch").start()


_warm_micro_kernel()
