"""What the CLI commands share: store checks, flag parsing, progress bars, run summaries."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from pipeline.errors import AcclabError
from pipeline.outputs.present import (
    DEFAULT_LIMIT,
    check_format,
    render,
)
from pipeline.run.assignments import parse_sets as parse_sets  # the one --set parser
from pipeline.sql import sandbox
from pipeline.sql.catalog import open_catalog, stored_run_ids
from pipeline.sql.loader import run_metric
from pipeline.store.store import BatchInfo, store_root

_STEPS_RE = re.compile(r"^(all|none|every=([1-9][0-9]*))$")


def check_limit(limit: int | None, show_all: bool = False) -> int | None:
    """``--limit N`` and ``--all`` as the row limit of a table (None: every row)."""
    if show_all:
        return None
    if limit is None:
        return DEFAULT_LIMIT
    if limit < 1:
        raise AcclabError("--limit must be at least 1 (or --all for every row)")
    return limit


def parse_steps(steps: str | None) -> int | None:
    """``all`` -> 1, ``none`` -> 0, ``every=N`` -> N (record every N-th step)."""
    if steps is None:
        return None
    m = _STEPS_RE.match(steps.strip())
    if not m:
        raise AcclabError(f"--steps must be all, none or every=N, not {steps!r}")
    if m.group(1) == "all":
        return 1
    if m.group(1) == "none":
        return 0
    return int(m.group(2))


def _where_to_point() -> str:
    return "point acclab at a store with --data-dir DIR or ACCLAB_DATA=DIR"


def readable_store(data_dir: Path) -> Path:
    """The absolute data directory of a command that reads the store (one line if absent)."""
    folder = Path(data_dir).expanduser().absolute()
    if not folder.exists():
        raise AcclabError(
            f"data directory {folder} does not exist (no store there): run a simulation "
            f"first, or {_where_to_point()}"
        )
    if not folder.is_dir():
        raise AcclabError(
            f"data directory {folder} is a file, not a directory: {_where_to_point()}"
        )
    root = store_root(folder)
    if root.exists() and not root.is_dir():
        raise AcclabError(f"store {root} is a file, not a directory: {_where_to_point()}")
    return folder


def writable_store(data_dir: Path) -> Path:
    """The absolute data directory of a command that may write batches, checked before any
    work and without leaving anything behind: not a file, its ``store`` not a file, and no
    file where the store would be created. Whether the store can be written is checked only
    when a batch must be computed (pipeline.store.store.require_writable, one line), so that
    a command answered wholly from a read-only store still answers."""
    folder = Path(data_dir).expanduser().absolute()
    if folder.exists() and not folder.is_dir():
        raise AcclabError(
            f"data directory {folder} is a file, not a directory: {_where_to_point()}"
        )
    root = store_root(folder)
    if root.exists() and not root.is_dir():
        raise AcclabError(f"store {root} is a file, not a directory: {_where_to_point()}")
    nearest = root
    while not nearest.exists():
        nearest = nearest.parent
    if not nearest.is_dir():
        raise AcclabError(f"{nearest} is a file: cannot create the store {root} under it")
    return folder


def catalog(
    data_dir: Path,
    where: str | None = None,
    option: str = "--where",
    *,
    checked: bool = False,
    **selection: Any,
) -> Any:
    """The sandboxed catalog: ``where`` checked as one expression (unless ``checked``), the
    connection locked (pipeline.sql.sandbox.lock_down; a no-op when open_catalog has locked it
    already); ``selection`` goes to open_catalog (study, run_ids, include_stale, notice)."""
    if where is not None and not checked:
        sandbox.check_expression(where, option)
    folder = readable_store(data_dir)
    con = _with_index_progress(lambda: open_catalog(folder, where=where, **selection))
    sandbox.lock_down(con, [store_root(folder)])
    return con


def _with_index_progress(open_it: Any) -> Any:
    """Run ``open_it``; a first index build of a big store draws a progress bar (started
    only then, so that an ordinary open prints nothing)."""
    from pipeline.store import index

    bars: list[Any] = []

    def seen(done: int, total: int) -> None:
        if not bars:
            bar = progress_bar(Console(stderr=True))
            bar.start()
            bars.append((bar, bar.add_task("indexing the store", total=total, label="")))
        bar, task = bars[0]
        bar.update(task, completed=done, label=f"{done} of {total} batches verified")

    index.PROGRESS = seen
    try:
        return open_it()
    finally:
        index.PROGRESS = None
        for bar, _ in bars:
            bar.stop()


def selection_hint(batch_ids: Sequence[str], sweep_id: str | None = None) -> str:
    """The ``--where`` that selects exactly the runs of these batches: every hint the CLI
    prints comes from here. A few batches are listed by id; more are named through the
    ``sweep_batches`` view (which lists every batch a sweep asked for, stored by it or
    before it, unlike ``runs.sweep_id``, which names the sweep that first stored a run)."""
    if len(batch_ids) <= 4 or sweep_id is None:
        listed = ", ".join(f"'{b}'" for b in batch_ids)
        return f'--where "batch_id in ({listed})"'
    return (
        f'--where "batch_id in (select batch_id from sweep_batches where sweep_id = '
        f"'{sweep_id}')\""
    )


def progress_bar(console: Console) -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[label]}"),
        console=console,
        transient=True,
    )


@dataclass(frozen=True)
class RunSummary:
    batch: BatchInfo
    throughput: pa.Table
    title: str = "vehicles through each detector"


def _config_file(path: Path | None, what: str = "config file") -> Path | None:
    """``--config``/``--file``: one line when it is missing or a directory."""
    if path is None:
        return None
    if path.is_dir():
        raise AcclabError(f"{what} {path} is a directory, not a file")
    if not path.is_file():
        raise AcclabError(f"{what} {path} does not exist")
    return path


def _stored(data_dir: Path, info: BatchInfo, metric: str = "throughput") -> RunSummary:
    con = catalog(data_dir, batch_ids=[info.batch_id])
    return RunSummary(info, run_metric(con, metric))


def show_run_summary(summary: RunSummary, fmt: str, out: Console) -> None:
    check_format(fmt)
    info = summary.batch
    for warning in info.warnings:  # on stderr: stdout may be JSON or CSV
        Console(stderr=True).print(  # one line each, never wrapped
            f"[yellow]warning:[/yellow] {escape(warning)}", highlight=False, soft_wrap=True
        )
    if fmt == "table":
        state = "already in the store" if info.cached else f"simulated in {info.wall_s:.2f} s"
        out.print(
            f"batch [bold]{info.batch_id}[/bold]: {len(info.run_ids)} run(s), {state}; "
            f"{info.rows.get('steps', 0)} step rows, {info.rows.get('events', 0)} events"
        )
    render(
        summary.throughput, fmt, title=summary.title, console=out, limit=20,
        more_hint="`acclab analyze throughput " + selection_hint([info.batch_id]) + "` for all",
    )  # fmt: skip


def _check_runs_exist(con: Any, run_ids: list[str] | None) -> None:
    if not run_ids:
        return
    found = set(stored_run_ids(con))
    missing = [r for r in run_ids if r not in found]
    if missing:
        raise AcclabError(f"no run {missing[0]!r} in the store (see `acclab runs`)")


def study_map(items: list[str] | None) -> dict[str, str] | None:
    """``--study NAME=ID`` pairs: read study ID where a figure or section reads NAME."""
    from pipeline.store.studies import check_id, check_name

    out: dict[str, str] = {}
    for item in items or []:
        name, sep, study_id = item.partition("=")
        if not sep or not name or not study_id:
            raise AcclabError(f"--study takes NAME=ID, not {item!r}")
        if name in out:
            raise AcclabError(f"--study {name} given twice")
        out[check_name(name)] = check_id(study_id)
    return out or None


# ---------------------------------------------------------------- SUMO


def scenario_path(path: Path) -> str:
    """An external SUMO scenario: a directory (net, flows, turns) or a ``.sumocfg`` file."""
    if path.is_dir():
        return str(path.resolve())
    if path.suffix == ".sumocfg":
        if not path.is_file():
            raise AcclabError(f"scenario file {path} does not exist")
        return str(path.resolve())
    if path.exists():
        raise AcclabError(f"scenario {path} is neither a directory nor a .sumocfg file")
    raise AcclabError(f"scenario {path} does not exist")


def seed_range(text: str, flag: str) -> tuple[int, ...]:
    """Seeds FIRST-LAST (both included), e.g. ``1-40``; one line for anything else."""
    first, sep, last = text.strip().partition("-")
    if not (sep and first.strip().isdigit() and last.strip().isdigit()):
        raise AcclabError(f"{flag} takes FIRST-LAST, e.g. 1-40, not {text!r}")
    lo, hi = int(first), int(last)
    if hi < lo:
        raise AcclabError(f"{flag} {text}: the last seed is below the first")
    return tuple(range(lo, hi + 1))
