"""acclab's Python API, for notebooks: the same store, studies and sandboxed SQL as the CLI.

    import acclab

    store = acclab.Store("data")               # the store the CLI writes (--data-dir)
    store.studies()                            # polars DataFrame: study, batches, status, ...
    store.reproduce("throughput")              # run (or reuse) a study, get its table
    store.table("penetration", study="penetration")   # any view or metric, one study
    store.sql("select model, count(*) as n from runs group by model")
    store.check()                              # data tests: {test: failing rows}
    result = store.run("micro", model="iidm", share=0.5, kind="cacc", replicates=20)
    store.table("throughput", run_ids=result.run_ids)

Every table comes back as a polars DataFrame built from the Arrow table without copying
(``arrow=True`` returns the Arrow table itself). Queries run on the same sandboxed
connection as ``acclab sql``: one SELECT, reading the store and writing nowhere.
"""

from __future__ import annotations

import contextlib
import functools
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import polars as pl
import pyarrow as pa
from pydantic import ValidationError

from pipeline import commands
from pipeline.errors import AcclabError, one_line
from pipeline.outputs.files import protect as protect_store
from pipeline.run.runner import build_config, ensure_batch
from pipeline.run.sweep import SweepSpec, run_sweep
from pipeline.sql import sandbox
from pipeline.sql.catalog import Catalog, open_catalog, study_status
from pipeline.sql.loader import metric_names, read_table
from pipeline.store import index, studies
from pipeline.store.store import store_root
from pipeline.studies import check_sweep_name, command_for, run_named_sweep
from pipeline.studies import definition as study_definition
from pipeline.studies.base import run_study

__all__ = ["AcclabError", "RunResult", "Store", "SweepResult"]

Frame = pl.DataFrame | pa.Table


@dataclass(frozen=True)
class RunResult:
    """One stored batch: its id, its runs, whether it was already in the store."""

    batch_id: str
    run_ids: tuple[str, ...]
    cached: bool


@dataclass(frozen=True)
class SweepResult:
    sweep_id: str
    batch_ids: tuple[str, ...]
    run_ids: tuple[str, ...]
    ran: int
    cached: int


F = TypeVar("F", bound=Callable[..., Any])


def _api(method: F) -> F:
    """Bad input raises AcclabError only: a pydantic ValidationError becomes its one line."""

    @functools.wraps(method)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return method(*args, **kwargs)
        except ValidationError as exc:
            raise AcclabError(one_line(exc)) from None

    return wrapper  # type: ignore[return-value]


@contextlib.contextmanager
def _workers_without_main() -> Iterator[None]:
    """Worker processes that do not re-run the caller's script.

    Local sweeps run in processes forked from a server (multiprocessing's forkserver), and
    such a process first imports the main module of its parent, which for a plain script
    (``python example.py``) runs the script again: without an ``if __name__ ==
    "__main__":`` guard it would start a sweep of its own. The workers need nothing of the
    caller's script (the tasks are acclab's own functions), so while acclab starts them the
    main module's ``__file__`` and ``__spec__`` are hidden from multiprocessing, and
    restored after: a script needs no guard.
    """
    main = sys.modules.get("__main__")
    saved = {k: main.__dict__[k] for k in ("__file__", "__spec__") if main and k in main.__dict__}
    if main is None or not saved:
        yield
        return
    try:
        main.__dict__.pop("__file__", None)
        main.__dict__["__spec__"] = None
        yield
    finally:
        main.__dict__.update(saved)
        if "__spec__" not in saved:
            main.__dict__.pop("__spec__", None)


def _frame(table: pa.Table, arrow: bool) -> Frame:
    return table if arrow else pl.from_arrow(table)  # type: ignore[return-value]


class Store:
    """A run store (``<data_dir>/store``), read and written as the CLI does."""

    def __init__(self, data_dir: str | Path = "data") -> None:
        self.data_dir = Path(data_dir).expanduser().absolute()
        protect_store(store_root(self.data_dir))  # no output of this process writes there

    def __repr__(self) -> str:
        return f"acclab.Store({str(self.data_dir)!r})"

    # -- reading -------------------------------------------------------------------------

    @_api
    def connect(
        self,
        *,
        study: str | None = None,
        where: str | None = None,
        run_ids: list[str] | None = None,
        include_stale: bool = False,
        timeout_s: float = sandbox.DEFAULT_TIMEOUT_S,
        memory: str = sandbox.DEFAULT_MEMORY,
    ) -> sandbox.Sandboxed:
        """The sandboxed connection of ``acclab sql`` over the store (or one study, or a
        selection): ``.sql(query)`` runs one SELECT under the time and memory limits and
        returns its rows (``.pl()``, ``.arrow()``, ``.fetchall()``); nothing can be written."""
        limits = sandbox.Limits(timeout_s, memory)
        return sandbox.Sandboxed(
            self._catalog(study=study, where=where, run_ids=run_ids,
                          include_stale=include_stale, memory_limit=limits.memory),
            limits,
        )  # fmt: skip

    def _catalog(
        self,
        *,
        study: str | None = None,
        where: str | None = None,
        run_ids: list[str] | None = None,
        include_stale: bool = False,
        memory_limit: str | None = None,
    ) -> Catalog:
        commands.readable_store(self.data_dir)
        if where is not None:
            sandbox.check_expression(where)
        return open_catalog(
            self.data_dir, study=study, where=where, run_ids=run_ids,
            include_stale=include_stale, notice=None, memory_limit=memory_limit,
        )  # fmt: skip

    @_api
    def sql(
        self,
        query: str,
        *,
        study: str | None = None,
        where: str | None = None,
        arrow: bool = False,
        timeout_s: float = sandbox.DEFAULT_TIMEOUT_S,
        memory: str = sandbox.DEFAULT_MEMORY,
    ) -> Frame:
        """One SELECT over the views (runs, steps, events, links, every metric), under the
        time and memory limits of ``acclab sql``."""
        sandbox.check_query(None, query)
        con = self.connect(study=study, where=where, timeout_s=timeout_s, memory=memory)
        return _frame(con.sql(query).arrow(), arrow)

    @_api
    def table(
        self,
        name: str,
        *,
        study: str | None = None,
        where: str | None = None,
        run_ids: list[str] | None = None,
        variables: dict[str, Any] | None = None,
        arrow: bool = False,
    ) -> Frame:
        """A view (``runs``, ``events``, ...) or metric (``penetration``, ``travel_times``)."""
        known = {"runs", "steps", "events", "links", "batches", "study_batches", *metric_names()}
        if name not in known:
            raise AcclabError(f"unknown table {name!r} (known: {', '.join(sorted(known))})")
        sandbox.check_variables(variables, name if name in metric_names() else None)
        con = self._catalog(study=study, where=where, run_ids=run_ids)
        return _frame(read_table(con, name, variables=variables), arrow)

    @_api
    def runs(self, *, study: str | None = None, where: str | None = None) -> Frame:
        return self.table("runs", study=study, where=where)

    @_api
    def check(self, *, study: str | None = None, arrow: bool = False) -> dict[str, Frame]:
        """The data tests of ``queries/tests`` (``acclab check``): {test name: the rows that
        break its rule}, every frame empty when the store (or the study) passes."""
        from pipeline.sql.checks import run_data_tests

        con = self.connect(study=study)
        return {r.name: _frame(r.failing, arrow) for r in run_data_tests(con, study_id=study)}

    @_api
    def studies(self) -> pl.DataFrame:
        """Every study: batches, runs, status (ready, or stale/missing), its command."""
        commands.readable_store(self.data_dir)
        state = index.scan(self.data_dir, check_files=False)
        runs_per_batch: dict[str, int] = {}
        for batch_id in state.runs.column("batch_id").to_pylist():
            runs_per_batch[batch_id] = runs_per_batch.get(batch_id, 0) + 1
        rows = []
        for record in studies.all_studies(self.data_dir):
            status = study_status(self.data_dir, record.study_id, state)
            rows.append(
                {
                    "study": record.study_id,
                    "name": record.name,
                    "batches": len(record.roles),
                    "runs": sum(runs_per_batch.get(b, 0) for b in record.batch_ids),
                    "ready": status.ready,
                    "stale": len(status.stale),
                    "missing": len(status.missing),
                    "command": command_for(record),
                }
            )
        return pl.DataFrame(
            rows,
            schema={"study": pl.String, "name": pl.String, "batches": pl.Int64,
                    "runs": pl.Int64, "ready": pl.Boolean, "stale": pl.Int64,
                    "missing": pl.Int64, "command": pl.String},
        )  # fmt: skip

    # -- running -------------------------------------------------------------------------

    @_api
    def run(self, simulator: str, **config: Any) -> RunResult:
        """Run (or find) one batch: ``store.run("micro", model="iidm", share=0.5)``."""
        commands.writable_store(self.data_dir)
        info = ensure_batch(self.data_dir, simulator, build_config(simulator, config))
        return RunResult(info.batch_id, info.run_ids, info.cached)

    @_api
    def import_hires(self, events: str | Path, config: str | Path | None = None) -> list[RunResult]:
        """Import a controller event log (``acclab import hires``, docs/atspm.md): one batch
        of one run per device, in the order the devices first appear in the log."""
        from pipeline.ingest.hires import import_hires

        commands.writable_store(self.data_dir)
        imported = import_hires(
            self.data_dir, Path(events), Path(config) if config is not None else None
        )
        return [RunResult(b.batch_id, b.run_ids, b.cached) for b in imported.batches]

    @_api
    def sweep(
        self,
        simulator: str,
        grid: dict[str, list[Any]],
        *,
        base: dict[str, Any] | None = None,
        replicates: int | None = None,
        name: str | None = None,
        workers: int | None = None,
        scheduler: str | None = None,
    ) -> SweepResult:
        """Every combination of ``grid`` on top of ``base``, one batch each, resumable; a
        ``name`` makes it a study (``table(..., study=name)``), checked before anything runs
        (the paper's study names are reserved)."""
        if name is not None:
            check_sweep_name(name)
        commands.writable_store(self.data_dir)
        spec = SweepSpec(
            simulator=simulator, base=base or {}, grid=grid, replicates=replicates, name=name
        )
        spec.configs()  # every grid point checked before anything runs
        with _workers_without_main():
            if name:
                result = run_named_sweep(
                    self.data_dir, spec.model_dump(mode="json"), workers=workers,
                    scheduler=scheduler,
                ).detail  # fmt: skip
            else:
                result = run_sweep(self.data_dir, spec, workers=workers, scheduler=scheduler)
        return SweepResult(
            result.sweep_id, result.batch_ids, result.run_ids, result.ran, result.cached
        )

    @_api
    def reproduce(
        self,
        name: str,
        *,
        arrow: bool = False,
        workers: int | None = None,
        scheduler: str | None = None,
        **params: Any,
    ) -> Any:
        """Run (or reuse) one of the paper's studies and return its table (``arterial``:
        a dict of tables): ``throughput`` (or ``table3``), ``penetration``, ``ordering``,
        ``macro``, ``arterial``; ``params`` are its definition's (``pipeline.studies``):
        ``orderings=10``, ``seeds=(1, 2)``, ``scenario="city.sumocfg"``."""
        definition = study_definition(name)
        parsed = definition.parse(params)
        commands.writable_store(self.data_dir)
        with _workers_without_main():
            out = run_study(
                self.data_dir, definition, parsed, workers=workers, scheduler=scheduler
            ).tables
        if isinstance(out, dict):
            return {k: _frame(v, arrow) for k, v in out.items()}
        return _frame(out, arrow)
