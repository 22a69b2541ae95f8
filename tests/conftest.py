"""Suite-wide: stores without fsync, compiled modules cached, and the files with a test
marked ``slow`` handed to the workers first.

Stores: ``ACCLAB_FSYNC=0`` (unless the environment sets it): the test stores are thrown
away, and syncing every batch to disk was about a twentieth of the suite's time. Batches
are still written to a temporary directory and renamed into place, so what a killed process
leaves is what it leaves without the setting; ``tests/pipeline/store/test_store.py`` checks
both settings.

Workers: ``ACCLAB_WORKERS=1`` (unless the environment sets it): a sweep or study runs its
batches in the test's own process. pytest-xdist already keeps every core busy; a pool of the
sweep's own only added a fork server that imports the simulators again (about 2 s of CPU a
sweep) and more processes than cores. The tests of the pool, its signals and kill -9 ask for
``--workers 2`` (``workers=2``) themselves.

Compiled kernels: the micro and macro kernels are numba functions cached beside their
source (``__pycache__/*.nbi``, ``*.nbc``). In a fresh clone (every CI run) there is no
cache yet, and every process that simulated before one was written compiled them again:
both workers and the sweep workers they start, about 30 s of the suite. Before the workers
start, the controller compiles them once in a subprocess (about 6 s) when their cache is
missing or older than their source; numba itself still decides whether a cache is valid.

Caching: with PYTHONDONTWRITEBYTECODE set (as on some CI machines), every worker and every
subprocess a test starts would compile the whole product from source, and pytest would
rewrite the asserts of every test file again (seconds per process). The suite writes
``__pycache__`` anyway (ignored by git); subprocesses read it even when they may not write.

Order:
pytest-xdist (``--dist loadfile``) hands whole files to the workers in collection order, so a
long file collected last keeps one worker busy while the other waits: with the long files
first, the last ones to start are short and both cores stay busy to the end. Among the long
files, those that read a shared build (below) take turns with those that do not, so that the
worker that waits for another's build has a file of its own meanwhile. The order of the files
is otherwise kept, and so is the order of the tests within a file.

Shared fixtures: a few session fixtures (the study store, the 3-minute SUMO runs) are built
once per test session, not once per worker: ``shared_build`` builds into a directory beside
the workers' own, under a file lock, and every worker reads what the first one wrote (the
tests only read them; a test that changes a store copies it first).

The CLI's command tree: typer's CliRunner rebuilds the click command of ``cli.app`` on every
invoke (about 30 ms of introspection of every command's signature, several hundred times in
the suite); it is built once per app here. A real ``acclab`` process builds it once anyway.
"""

from __future__ import annotations

import fcntl
import itertools
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import typer.testing

os.environ.setdefault("ACCLAB_FSYNC", "0")  # inherited by every subprocess a test starts
os.environ.setdefault("ACCLAB_WORKERS", "1")  # sweeps in the calling process (see above)
# A suite started in the background by a shell script inherits SIGINT ignored (POSIX shells
# ignore it in asynchronous commands), and so would every CLI a test starts, where acclab
# keeps it ignored: the tests of Ctrl-C need Python's own handling in the processes they start
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
sys.dont_write_bytecode = False

ROOT = Path(__file__).resolve().parents[1]
_KERNELS = (
    ROOT / "simulators" / "micro" / "kernel.py",
    ROOT / "simulators" / "macro" / "kernel.py",
)
_COMPILE_KERNELS = """
from simulators.macro import MacroConfig, simulate as simulate_macro
from simulators.micro import MicroConfig, simulate as simulate_micro
for model in ("gipps", "iidm", "helly"):
    for experiment in ("free_road", "red_light"):
        simulate_micro(MicroConfig(model=model, experiment=experiment, n_vehicles=5,
                                   duration_s=2.0))
        simulate_macro(MacroConfig(model=model, experiment=experiment, duration_s=2.0))
"""


def _kernel_cache_is_current() -> bool:
    for source in _KERNELS:
        index = list((source.parent / "__pycache__").glob(f"{source.stem}.*.nbi"))
        if not index or min(p.stat().st_mtime for p in index) < source.stat().st_mtime:
            return False
    return True


def pytest_configure(config: pytest.Config) -> None:
    if os.environ.get("PYTEST_XDIST_WORKER") is None and not _kernel_cache_is_current():
        # a failure here is the tests' to report: they compile the kernels themselves
        subprocess.run([sys.executable, "-c", _COMPILE_KERNELS], cwd=ROOT, check=False,
                       capture_output=True, timeout=600)  # fmt: skip


_build_command = typer.testing._get_command
_commands: dict[object, object] = {}


def _command_of(app):  # the app as key keeps it alive, so no other app takes its place
    if app not in _commands:
        _commands[app] = _build_command(app)
    return _commands[app]


typer.testing._get_command = _command_of


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    files = list(dict.fromkeys(item.path for item in items))
    slow = {item.path for item in items if item.get_closest_marker("slow") is not None}
    shared = {item.path for item in items if "shared_build" in getattr(item, "fixturenames", ())}
    # the slow files first, those that read a shared build taking turns with those that do
    # not: while one worker builds the study store, the other has a file of its own to run
    first = [f for f in files if f in slow and f in shared]
    other = [f for f in files if f in slow and f not in shared]
    turns = [f for pair in itertools.zip_longest(first, other) for f in pair if f is not None]
    rank = {f: i for i, f in enumerate(turns)}
    # sort is stable: the other files, and the tests within each file, keep their order
    items.sort(key=lambda item: rank.get(item.path, len(rank)))


def _shared_build(
    factory: pytest.TempPathFactory, name: str, build: Callable[[Path], None]
) -> Path:
    """``build(directory)`` once per session, whichever worker asks first; returns the
    directory. A build that fails leaves nothing marked done: the next asker builds again."""
    base = factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base  # beside gw0, gw1
    target = root / f"shared-{name}"
    with open(root / f"shared-{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not (target / ".built").is_file():
            shutil.rmtree(target, ignore_errors=True)
            target.mkdir()
            build(target)
            (target / ".built").touch()
    return target


@pytest.fixture(scope="session")
def shared_build(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """``shared_build(name, build)``: see :func:`_shared_build`."""
    return lambda name, build: _shared_build(tmp_path_factory, name, build)


@pytest.fixture(scope="session")
def table3_store(shared_build) -> Path:
    """A data directory holding the table3 study alone (``acclab reproduce throughput``: 18
    micro runs), built once per session; a test that writes copies it first."""
    from pipeline import studies

    def build(directory: Path) -> None:
        studies.reproduce(directory / "data", "table3")

    return shared_build("table3-store", build) / "data"
