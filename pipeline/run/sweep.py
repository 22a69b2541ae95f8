"""Sweeps: a grid over any config fields, run as many batches, resumable, local or on Dask.

A sweep is a frozen :class:`SweepSpec` (simulator, base values, grid, replicates). Its id
is a digest of the spec, so the same sweep asked again is the same sweep: every grid
point is one batch with a deterministic id, and a batch already complete in the store is
not run again. Killing a sweep (kill -9 included) loses at most the batches in flight,
which were being written to temporary directories that the catalog never reads; rerunning
it runs only what is missing.

Execution: a local process pool over all cores by default (``ACCLAB_WORKERS=N``: N
processes, as when ``workers=N`` is given; 1 runs the batches in the calling process);
with ``scheduler`` set to a Dask address (``tcp://HOST:PORT``) the same tasks run on a
``distributed`` cluster, whose workers must see the same data directory (a shared
filesystem). A task simulates and writes its own batch, so results are byte-identical
whichever way they ran.

Signals: while a sweep runs in the main thread, SIGINT and SIGTERM raise
:class:`SweepInterrupted` (the CLI prints its one line and exits 128 + the signal: 130, 143)
after the local workers were terminated (SIGTERM, then SIGKILL after 2 s), or the sweep's
tasks cancelled on the Dask cluster (the tasks running there end, nothing else of the
sweep starts), and the stored batches counted. A local worker also dies with its parent: it
ignores SIGINT (the parent decides), asks the kernel for SIGKILL when its parent (the fork
server, which exits when the sweep's process does) dies (``prctl(PR_SET_PDEATHSIG)``,
Linux), and polls the sweep's process, so that even ``kill -9`` of the sweep leaves no
worker simulating. Nothing is written before the sweep is known to be runnable: a Dask
scheduler is reached before the sweep manifest is written.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import itertools
import json
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from eventlog.identity import FrozenConfig
from pipeline.errors import AcclabError, one_line
from pipeline.run.assignments import parse_sets
from pipeline.run.runner import SIMULATORS, batch_id_for, build_config, ensure_batch, read_toml
from pipeline.store import store

SWEEPS_DIR = store.SWEEPS_DIR

WORKERS_ENV = "ACCLAB_WORKERS"  # the default number of local worker processes


class SweepSpec(BaseModel):
    """What to run: every combination of ``grid`` values on top of ``base``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    simulator: str = "micro"
    base: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    replicates: int | None = Field(None, ge=1, description="orderings per grid point")
    name: str | None = None

    def canonical_json(self) -> str:
        return json.dumps(self.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))

    @property
    def sweep_id(self) -> str:
        digest = hashlib.sha256(self.canonical_json().encode()).hexdigest()[:12]
        return f"sweep-{digest}"

    def points(self) -> list[dict[str, Any]]:
        keys = list(self.grid)
        for key in keys:
            if not self.grid[key]:
                raise AcclabError(f"grid field {key!r} has no values")
        combos = itertools.product(*(self.grid[k] for k in keys)) if keys else [()]
        points = []
        for combo in combos:
            values = dict(self.base)
            values.update(zip(keys, combo, strict=True))
            if self.replicates is not None:
                values["replicates"] = self.replicates
            points.append(values)
        return points

    def configs(self) -> list[FrozenConfig]:
        """Every grid point validated up front: one bad value stops the sweep before it runs."""
        if self.simulator not in SIMULATORS:
            raise AcclabError(f"unknown simulator {self.simulator!r}")
        configs = []
        for values in self.points():
            try:
                configs.append(build_config(self.simulator, values))
            except AcclabError as exc:
                shown = {k: values[k] for k in self.grid}
                raise AcclabError(f"grid point {shown}: {exc}") from None
        return configs


def spec_from(
    simulator: str,
    *,
    toml_file: Path | None = None,
    assignments: list[str] | None = None,
    base: dict[str, Any] | None = None,
    replicates: int | None = None,
    name: str | None = None,
) -> SweepSpec:
    """A spec from a TOML file (keys simulator, name, replicates, [base], [grid]) and flags."""
    data = read_toml(toml_file)
    merged_base = dict(data.get("base", {}))
    merged_base.update(base or {})
    grid = dict(data.get("grid", {}))
    grid.update(parse_sets(assignments, lists=True))
    unknown = set(data) - {"simulator", "name", "replicates", "base", "grid"}
    if unknown:
        raise AcclabError(f"unknown sweep keys {sorted(unknown)} in {toml_file}")
    try:
        return SweepSpec(
            simulator=data.get("simulator", simulator),
            base=merged_base,
            grid=grid,
            replicates=replicates if replicates is not None else data.get("replicates"),
            name=name if name is not None else data.get("name"),
        )
    except ValidationError as exc:
        raise AcclabError(one_line(exc)) from None


@dataclass(frozen=True)
class SweepResult:
    sweep_id: str
    batch_ids: tuple[str, ...]
    ran: int
    cached: int
    wall_s: float
    run_ids: tuple[str, ...]


Progress = Callable[[int, int, str], None]  # (runs done, runs in all, label)


class _Signalled(BaseException):
    """Raised in the main thread by SIGTERM/SIGINT while a sweep runs (like KeyboardInterrupt,
    not an Exception: nothing on the way may swallow it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


class SweepInterrupted(Exception):
    """A sweep stopped by a signal: what is stored, and that re-running finishes the rest."""

    def __init__(self, signum: int, stored: int, total: int) -> None:
        self.signum, self.stored, self.total = signum, stored, total
        name = signal.Signals(signum).name
        rest = total - stored
        super().__init__(
            f"interrupted by {name}: {stored} of {total} batches are stored; run the same "
            f"command again to finish the other {rest}"
            if rest
            else f"interrupted by {name}: all {total} batches are stored"
        )

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


@contextlib.contextmanager
def _signals_raise() -> Iterator[None]:
    """SIGINT and SIGTERM raise _Signalled in the main thread (elsewhere: no change)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise _Signalled(signum)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _task(data_dir: str, simulator: str, config: FrozenConfig, sweep_id: str) -> tuple[str, ...]:
    info = ensure_batch(Path(data_dir), simulator, config, sweep_id=sweep_id)
    return info.run_ids


def run_sweep(
    data_dir: Path,
    spec: SweepSpec,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    connect_timeout_s: float = 10.0,
) -> SweepResult:
    """Run every missing batch of ``spec``; return what the sweep holds when all are done."""
    started = time.perf_counter()
    n_workers = workers or (1 if scheduler else default_workers())  # checked before work
    configs = spec.configs()
    batch_ids = [batch_id_for(spec.simulator, c) for c in configs]
    if len(set(batch_ids)) != len(batch_ids):
        raise AcclabError("the grid has repeated points (two grid values give the same config)")
    existing = {b: store.existing_batch(data_dir, b) for b in batch_ids}
    todo = [(b, c) for b, c in zip(batch_ids, configs, strict=True) if existing[b] is None]
    if todo:  # a sweep answered wholly from the store runs on a read-only store too
        store.require_writable(data_dir)
    client = _connect(scheduler, connect_timeout_s) if todo and scheduler else None
    _write_sweep_manifest(data_dir, spec, batch_ids)  # only once the sweep can run
    run_ids: dict[str, tuple[str, ...]] = {b: i.run_ids for b, i in existing.items() if i}
    # progress counts runs (a batch holds `replicates` runs), so the rate is runs per second
    total_runs = sum(int(getattr(c, "replicates", 1)) for c in configs)
    done_runs = sum(len(ids) for ids in run_ids.values())
    if progress:
        progress(
            done_runs, total_runs, f"{len(configs) - len(todo)} batches stored" if run_ids else ""
        )
    if todo:
        if client is not None:
            results = _run_dask(data_dir, spec, todo, client)
        else:
            results = _run_local(data_dir, spec, todo, n_workers)
        try:
            with _signals_raise():
                for batch_id, ids in results:
                    run_ids[batch_id] = ids
                    done_runs += len(ids)
                    if progress:
                        progress(done_runs, total_runs, batch_id)
        except (_Signalled, KeyboardInterrupt) as exc:
            results.close()  # stops the workers (see _run_local) before counting
            signum = exc.signum if isinstance(exc, _Signalled) else int(signal.SIGINT)
            stored = sum(store.existing_batch(data_dir, b) is not None for b in batch_ids)
            raise SweepInterrupted(signum, stored, len(batch_ids)) from None
        finally:
            results.close()
    return SweepResult(
        sweep_id=spec.sweep_id,
        batch_ids=tuple(batch_ids),
        ran=len(todo),
        cached=len(configs) - len(todo),
        wall_s=time.perf_counter() - started,
        run_ids=tuple(r for b in batch_ids for r in run_ids[b]),
    )


def default_workers() -> int:
    """The local worker processes of a sweep not told how many: ``ACCLAB_WORKERS`` when it
    is set (a whole number from 1), else every core."""
    text = os.environ.get(WORKERS_ENV, "").strip()
    if not text:
        return os.cpu_count() or 1
    if not text.isdigit() or int(text) < 1:
        raise AcclabError(f"{WORKERS_ENV} must be a whole number from 1, not {text!r}")
    return int(text)


def _run_local(data_dir: Path, spec: SweepSpec, todo: list, workers: int):
    n_workers = max(1, min(workers, len(todo)))
    if n_workers == 1:
        for batch_id, config in todo:
            yield batch_id, _task(str(data_dir), spec.simulator, config, spec.sweep_id)
        return
    # workers fork from a fresh server that has loaded the simulators (sweep_worker)
    from pipeline.run.sweep_worker import init_worker

    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["pipeline.run.sweep_worker"])
    pool = cf.ProcessPoolExecutor(
        max_workers=n_workers, mp_context=context, initializer=init_worker,
        initargs=(os.getpid(),),
    )  # fmt: skip
    futures: dict[cf.Future, str] = {}
    try:
        for batch_id, config in todo:
            future = pool.submit(_task, str(data_dir), spec.simulator, config, spec.sweep_id)
            futures[future] = batch_id
        for future in cf.as_completed(futures):
            yield futures[future], _result(future)
    except BaseException:  # a signal, a failed task, or the caller closing us (GeneratorExit)
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def _stop_pool(pool: cf.ProcessPoolExecutor, grace_s: float = 2.0) -> None:
    """End the worker processes now: SIGTERM, then SIGKILL for any still alive after
    ``grace_s``; the executor then fails every pending future as broken. (The executor has
    no public way to end running tasks; ``_processes`` is its map of worker processes,
    ``_executor_manager_thread`` the thread that fails the futures of a broken pool.
    Futures are not cancelled first: on Python 3.11 the executor's thread raises
    InvalidStateError, with a traceback, when it fails a cancelled future.)"""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    deadline = time.monotonic() + grace_s
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(max(0.0, deadline - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join(1.0)
    pool.shutdown(wait=False)
    # Let the executor's manager thread finish failing the futures and close its wakeup
    # pipe now: Python 3.11's exit hook writes to that pipe unless it is closed already,
    # and a close racing with that write prints an OSError traceback (Bad file descriptor)
    # as the process exits.
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:
        with contextlib.suppress(Exception):
            manager.join(grace_s)


def _connect(scheduler: str, timeout_s: float) -> Any:
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise AcclabError("--scheduler needs the 'distributed' package") from None
    try:
        return Client(scheduler, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise AcclabError(f"cannot reach Dask scheduler {scheduler}: {one_line(exc)}") from None


def _run_dask(data_dir: Path, spec: SweepSpec, todo: list, client: Any):
    from distributed import as_completed

    with client:
        futures = {}
        try:
            for batch_id, config in todo:
                future = client.submit(
                    _task, str(Path(data_dir).resolve()), spec.simulator, config, spec.sweep_id,
                    key=f"{spec.sweep_id}-{batch_id}", pure=False,
                )  # fmt: skip
                futures[future] = batch_id
            for future in as_completed(list(futures)):
                yield futures[future], _result(future)
        except BaseException:  # a signal, a failed task, or the caller closing us (GeneratorExit)
            _cancel_on_cluster(client, list(futures))
            raise


def _cancel_on_cluster(client: Any, futures: list) -> None:
    """Cancel the sweep's tasks on the cluster (``force``: even if another client of the
    scheduler holds the same futures), so that none waits or starts once the sweep has
    stopped. A task already executing runs to its end (a worker cannot stop a running
    Python thread); its batch is written whole or not at all, like every batch. A scheduler
    that cannot be reached any more drops the tasks anyway when the client disconnects."""
    if not futures:
        return
    with contextlib.suppress(Exception):
        client.cancel(futures, force=True)


def _result(future) -> tuple[str, ...]:
    try:
        return future.result()
    except AcclabError:
        raise
    except Exception as exc:
        raise AcclabError(f"a sweep task failed: {type(exc).__name__}: {one_line(exc)}") from None


def _write_sweep_manifest(data_dir: Path, spec: SweepSpec, batch_ids: list[str]) -> None:
    folder = store.store_root(data_dir) / SWEEPS_DIR
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{spec.sweep_id}.json"
    if path.is_file():
        return
    tmp = folder / f".tmp-{spec.sweep_id}-{os.getpid()}.json"
    body = {
        "sweep_id": spec.sweep_id,
        "spec": json.loads(spec.canonical_json()),
        "batch_ids": batch_ids,
        "code_version": store.code_version(),
    }
    tmp.write_text(json.dumps(body, indent=2, sort_keys=True))
    os.replace(tmp, path)
