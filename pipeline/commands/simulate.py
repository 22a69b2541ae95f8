"""The commands that simulate: ``run micro|macro|sumo`` and ``sweep`` (``reproduce`` is
``pipeline.commands.reproduce``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow as pa
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from pipeline import studies
from pipeline.commands.common import (
    RunSummary,
    _config_file,
    _stored,
    catalog,
    parse_sets,
    parse_steps,
    progress_bar,
    scenario_path,
    selection_hint,
    writable_store,
)
from pipeline.commands.fields import canonical_choices
from pipeline.errors import AcclabError
from pipeline.outputs.present import (
    check_format,
    render,
)
from pipeline.run.runner import build_config, ensure_batch
from pipeline.sql.loader import run_query
from pipeline.store.store import BatchInfo


def merge_flags(flags: dict[str, Any], sets: dict[str, Any]) -> dict[str, Any]:
    """A run command's common flags (left at None: not given) and its ``--set`` values; a
    field given both ways is refused (which one would win is not obvious)."""
    given = {k: v for k, v in flags.items() if v is not None}
    both = sorted(set(given) & set(sets))
    if both:
        raise AcclabError(f"{both[0]} is given as a flag and as --set {both[0]}=...: give it once")
    return {**given, **sets}


def run_micro(
    data_dir: Path, values: dict[str, Any], steps: str | None, config_file: Path | None
) -> RunSummary:
    """``run micro``: ``values`` are config fields (flags and ``--set``); a pattern implies
    the pattern placement, and is tiled to the queue, never cut."""
    writable_store(data_dir)
    overrides = canonical_choices("micro", values)
    record_every = parse_steps(steps)
    if record_every is not None:
        overrides["record_every"] = record_every
    if overrides.get("pattern") is not None and overrides.get("placement") is None:
        overrides["placement"] = "pattern"  # a pattern implies the pattern placement
    config = build_config("micro", overrides, _config_file(config_file))
    pattern = getattr(config, "pattern", None)
    if pattern is not None and len(pattern) > config.n_vehicles:
        raise AcclabError(
            f"the pattern has {len(pattern)} vehicles but the queue {config.n_vehicles}: "
            f"give --set n_vehicles={len(pattern)} or a shorter pattern (it is tiled, never cut)"
        )
    return _stored(data_dir, ensure_batch(data_dir, "micro", config))


# ---------------------------------------------------------------- sweeps


def sweep_progress(bar: Progress, task: Any) -> Any:
    def update(done: int, total: int, label: str) -> None:
        bar.update(task, completed=done, total=total, label=label)

    return update


def sweep_bar(console: Console) -> Progress:
    """Runs done of all, percent, runs per second, elapsed and remaining time."""
    from rich.progress import ProgressColumn, TaskProgressColumn, TimeElapsedColumn
    from rich.text import Text

    class RunRate(ProgressColumn):
        def render(self, task: Any) -> Text:
            speed = task.finished_speed or task.speed
            if not speed:
                return Text("- runs/s")
            # SUMO runs take seconds each: s/run reads better than "0 runs/s"
            return Text(f"{speed:,.1f} runs/s" if speed >= 1 else f"{1 / speed:,.1f} s/run")

    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TaskProgressColumn(),
        RunRate(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[label]}"),
        console=console,
        transient=True,
    )


def sweep(
    data_dir: Path,
    simulator: str,
    assignments: list[str],
    toml_file: Path | None,
    replicates: int | None,
    steps: str | None,
    workers: int | None,
    scheduler: str | None,
    name: str | None,
    fmt: str,
    out: Console,
    err: Console,
) -> None:
    """``acclab sweep``; with a name (``--name`` or the TOML's) it is a study
    (``pipeline.studies.sweep``), its name checked before anything runs."""
    from pipeline.run.sweep import run_sweep, spec_from

    check_format(fmt)
    if name is not None:
        studies.check_sweep_name(name)
    if workers is not None and workers < 1:
        raise AcclabError("--workers must be at least 1")
    parse_sets(assignments, lists=True)  # a bad or repeated --set: refused before any check
    writable_store(data_dir)
    toml_file = _config_file(toml_file)
    base: dict[str, Any] = {}
    record_every = parse_steps(steps)
    if record_every is not None:
        base["record_every"] = record_every
    spec = spec_from(
        simulator,
        toml_file=toml_file,
        assignments=assignments,
        base=base,
        replicates=replicates,
        name=name,
    )
    if spec.name is not None:
        studies.check_sweep_name(spec.name)
    spec.configs()  # every grid point checked before anything runs or is written
    with sweep_bar(err) as bar:
        task = bar.add_task(spec.sweep_id, total=None, label="")
        progress = sweep_progress(bar, task)
        if spec.name:
            run = studies.run_named_sweep(
                data_dir, spec.model_dump(mode="json"), workers=workers, scheduler=scheduler,
                progress=progress,
            )  # fmt: skip
            result = run.detail
        else:
            result = run_sweep(
                data_dir, spec, workers=workers, scheduler=scheduler, progress=progress
            )
    table = pa.table(
        {
            "sweep_id": [result.sweep_id],
            "batches": [len(result.batch_ids)],
            "ran": [result.ran],
            "already_stored": [result.cached],
            "runs": [len(result.run_ids)],
            "wall_s": [round(result.wall_s, 3)],
        }
    )
    render(table, fmt, title="sweep", console=out)
    if fmt == "table":
        hint = f"--study {spec.name}" if spec.name else selection_hint(
            result.batch_ids, result.sweep_id
        )  # fmt: skip
        out.print(
            f"select its {len(result.run_ids)} runs with {hint}", highlight=False, markup=False
        )


def run_macro(
    data_dir: Path,
    values: dict[str, Any],
    paper_literal: bool,
    steps: str | None,
    config_file: Path | None,
) -> RunSummary:
    """``run macro``: ``--paper-literal`` first, the given fields over it."""
    writable_store(data_dir)
    overrides: dict[str, Any] = {}
    if paper_literal:
        from pipeline.run.engines import paper_literal as literal

        overrides.update(literal())
    overrides.update(canonical_choices("macro", values))
    record_every = parse_steps(steps)
    if record_every is not None:
        overrides["record_every"] = record_every
    config = build_config("macro", overrides, _config_file(config_file))
    return _stored(data_dir, ensure_batch(data_dir, "macro", config))


def _sumo_with_progress(data_dir: Path, config: Any) -> BatchInfo:
    """One SUMO batch with a bar of simulated time (the demand period as its total)."""
    from pipeline.run.engines import sumo_run_module

    sumo_run = sumo_run_module()

    with progress_bar(Console(stderr=True)) as bar:
        task = bar.add_task("SUMO", total=float(config.duration_s), label="simulated s")

        def seen(t_s: float, total_s: float) -> None:
            bar.update(task, completed=min(t_s, total_s), label=f"{t_s:,.0f} s simulated")

        sumo_run.PROGRESS = seen
        try:
            return ensure_batch(data_dir, "sumo", config)
        finally:
            sumo_run.PROGRESS = None


def run_sumo(
    data_dir: Path,
    values: dict[str, Any],
    scenario_dir: Path | None,
    config_file: Path | None,
) -> RunSummary:
    """``run sumo``: a comma-separated ``platoon_links`` is an edge list; ``--scenario`` (or
    ``--set scenario=PATH``) is checked and made absolute."""
    overrides = canonical_choices("sumo", values)
    links = overrides.get("platoon_links")
    if isinstance(links, str) and links not in ("base", "extra", "none", "auto"):
        overrides["platoon_links"] = [e.strip() for e in links.split(",") if e.strip()]
    scenario = overrides.get("scenario")
    if scenario_dir is not None:
        if scenario is not None:
            raise AcclabError("scenario is given as --scenario and as --set scenario=...")
        scenario = scenario_dir
    if scenario is not None and scenario != "arterial":
        overrides["scenario"] = scenario_path(Path(scenario))
    writable_store(data_dir)
    config = build_config("sumo", overrides, _config_file(config_file))
    info = _sumo_with_progress(data_dir, config)
    con = catalog(data_dir, batch_ids=[info.batch_id])
    table = run_query(con, "sumo_run_summary")
    return RunSummary(info, table, title="travel times (s) per route and vehicle type")
