"""What every study definition is made of, and the one way a study is run.

A definition (:class:`StudyDefinition`) declares a study once: its parameters (a pydantic
model whose defaults are the paper's), the batches it runs for given parameters (``plan``:
configs or sweep grids, seeds and replicates), how its tables are read from a catalog
restricted to the study (``read``, over named views), the figures and report sections that
read it, and the ``acclab`` command that reproduces it. :func:`run_study` is the one
function that runs a definition: ``acclab reproduce NAME``, ``acclab.Store.reproduce`` and
``acclab sweep --name`` all call it, and it writes the study record only once every batch
is stored (a failed study leaves no record, nor the sweep records it created).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
from pydantic import BaseModel, ConfigDict, ValidationError

from pipeline.errors import AcclabError, one_line
from pipeline.run.runner import build_config, ensure_batch
from pipeline.run.sweep import SweepResult, SweepSpec, run_sweep
from pipeline.sql.catalog import open_catalog
from pipeline.store import store, studies

# progress(done, total, label): runs done of all the study's runs
Progress = Callable[[int, int, str], None]
Tables = pa.Table | dict[str, pa.Table]


class StudyParams(BaseModel):
    """A study's parameters: frozen, no unknown keys; the defaults are the paper's."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    def record(self) -> dict[str, Any]:
        """The parameters as the study record keeps them (JSON values)."""
        return self.model_dump(mode="json")


@dataclass
class Execution:
    """How the batches of one study run: workers, scheduler, one progress total."""

    data_dir: Path
    workers: int | None = None
    scheduler: str | None = None
    progress: Progress | None = None
    created_sweeps: list[Path] = field(default_factory=list)
    done: int = 0

    def configs(
        self, simulator: str, items: list[tuple[str, dict[str, Any]]], total: int | None = None
    ) -> dict[str, str]:
        """One batch per (role, config overrides), in order: {batch_id: role}."""
        configs = [(role, build_config(simulator, o)) for role, o in items]  # all checked first
        total = total if total is not None else self.done + len(configs)
        roles: dict[str, str] = {}
        for role, config in configs:
            info = ensure_batch(self.data_dir, simulator, config)
            roles[info.batch_id] = role
            self.done += 1
            if self.progress:
                self.progress(self.done, total, role)
        return roles

    def sweep(self, spec: SweepSpec, progress: Progress | None) -> SweepResult:
        """One sweep; a sweep record it creates is remembered (removed if the study fails)."""
        manifest = store.store_root(self.data_dir) / store.SWEEPS_DIR / f"{spec.sweep_id}.json"
        fresh = not manifest.exists()
        try:
            return run_sweep(
                self.data_dir, spec, workers=self.workers, scheduler=self.scheduler,
                progress=progress,
            )  # fmt: skip
        finally:
            if fresh and manifest.exists():
                self.created_sweeps.append(manifest)

    def sweeps(self, specs: list[SweepSpec]) -> dict[str, str]:
        """Several sweeps as one job (the progress callback sees one running total):
        {batch_id: role} in sweep order, the role naming the sweep and the grid point."""
        for spec in specs:
            spec.configs()  # every grid point validated before anything runs or is written
        total = self.done + sum(len(s.points()) * (s.replicates or 1) for s in specs)
        roles: dict[str, str] = {}
        for spec in specs:
            offset = self.done

            def shifted(done: int, _total: int, label: str, offset: int = offset) -> None:
                if self.progress:
                    self.progress(offset + done, total, label)

            result = self.sweep(spec, shifted)
            for point, batch_id in zip(spec.points(), result.batch_ids, strict=True):
                grid = ",".join(f"{k}={point[k]}" for k in spec.grid)
                roles[batch_id] = f"{spec.name}:{grid}" if grid else str(spec.name)
            self.done = offset + len(result.run_ids)
        return roles


@dataclass(frozen=True)
class Plan:
    """What running a study stored: its batches with their roles (and, for a sweep, the
    sweep's own result)."""

    roles: dict[str, str]
    detail: Any = None


@dataclass(frozen=True)
class StudyDefinition:
    """One study, declared once (see the module docstring)."""

    name: str  # the definition's name, and the id of its default study
    verb: str  # what follows ``acclab`` in its command, e.g. "reproduce throughput"
    params: type[StudyParams]
    plan: Callable[[Execution, Any], Plan]
    read: Callable[[Any, str], Tables]  # (catalog over the study, study id) -> its tables
    views: tuple[str, ...] = ()  # the named views its tables read
    figures: tuple[str, ...] = ()  # the figures (pipeline.outputs.figures) that read it
    report_sections: tuple[str, ...] = ()  # the report's sections that read it
    flags: Callable[[Any], list[str]] = lambda _p: []  # CLI flags of non-default params
    study_name: Callable[[Any], str] | None = None  # default: the definition's name
    variants: bool = True  # other parameters make another study (name-<digest>)
    param_flags: dict[str, str] = field(default_factory=dict)  # parameter -> its CLI flag

    def parse(self, values: dict[str, Any]) -> Any:
        """The parameters from keyword values (one line for a bad or unknown one, naming
        the parameter and its flag)."""
        try:
            return self.params.model_validate(values)
        except ValidationError as exc:
            message = one_line(exc)
            head, sep, rest = message.partition(":")
            key = head.split(".")[0]
            if sep and key in self.param_flags:
                message = f"{head} ({self.param_flags[key]}):{rest}"
            raise AcclabError(f"study {self.name}: {message}") from None

    def defaults(self) -> dict[str, Any]:
        return self.params().record()

    def name_for(self, params: Any) -> str:
        return self.study_name(params) if self.study_name else self.name

    def study_id(self, params: Any) -> str:
        defaults = self.defaults() if self.variants else None
        return studies.study_id_for(self.name_for(params), params.record(), defaults)

    def command(self, params: Any) -> str:
        return " ".join(["acclab", self.verb, *self.flags(params)])


@dataclass(frozen=True)
class StudyRun:
    """A study that ran: its id, its record's batches, its tables (and plan detail)."""

    study_id: str
    definition: StudyDefinition
    params: Any
    roles: dict[str, str]
    tables: Tables
    detail: Any = None


@contextlib.contextmanager
def _no_sweep_records_on_failure(execution: Execution) -> Iterator[None]:
    """A study that fails part-way leaves no sweep record it created (its stored batches
    stay: they are complete, verified batches that a re-run reuses)."""
    try:
        yield
    except BaseException:
        for manifest in execution.created_sweeps:
            with contextlib.suppress(OSError):
                manifest.unlink()
        raise


def run_study(
    data_dir: Path,
    definition: StudyDefinition,
    params: Any,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    read: bool = True,
) -> StudyRun:
    """Run (or find) every batch of the study, record exactly them, read its tables."""
    if workers is not None and workers < 1:
        raise AcclabError("--workers must be at least 1")
    study_id = definition.study_id(params)
    existing = studies.load(data_dir, study_id)
    if existing is not None and existing.definition != definition.name:
        raise AcclabError(
            f"study {study_id!r} in the store is a study of kind {existing.definition!r}, "
            f"not {definition.name!r}: choose another name"
        )
    execution = Execution(data_dir, workers, scheduler, progress)
    with _no_sweep_records_on_failure(execution):
        plan = definition.plan(execution, params)
        studies.save(
            data_dir, study_id, definition.name_for(params), definition.name, params.record(),
            plan.roles,
        )  # fmt: skip
    tables = definition.read(open_catalog(data_dir, study=study_id), study_id) if read else {}
    return StudyRun(study_id, definition, params, plan.roles, tables, plan.detail)
