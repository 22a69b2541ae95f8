"""The commands that draw or write files: ``view``, ``plot`` and ``report``."""

from __future__ import annotations

from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Any

from rich.console import Console

from pipeline.commands.common import _check_runs_exist, catalog, progress_bar, readable_store
from pipeline.errors import AcclabError
from pipeline.outputs import files as outputs
from pipeline.sql import sandbox
from pipeline.studies import check_study_map

# ---------------------------------------------------------------- view, plot, report


def view(
    data_dir: Path,
    run_ids: list[str],
    out_file: Path | None,
    spawn: bool,
    align_start: bool,
    out: Console,
) -> None:
    from pipeline.outputs.viewer import record_runs

    if not 1 <= len(run_ids) <= 2:
        raise AcclabError("give one run id, or two to see them side by side")
    con = catalog(data_dir)
    _check_runs_exist(con, run_ids)
    if out_file is None:
        views = readable_store(data_dir) / "views"
        if views.exists() and not views.is_dir():
            raise AcclabError(f"{views} is a file, not a directory: give --out FILE.rrd")
        try:
            views.mkdir(exist_ok=True)
        except OSError as exc:
            raise AcclabError(
                f"cannot create {views}: {exc.strerror}: give --out FILE.rrd"
            ) from None
        out_file = views / f"{'_'.join(run_ids)}.rrd"
    path = outputs.check_target(out_file, "recording")
    recording = record_runs(con, run_ids, path, spawn=spawn, align_start=align_start)
    out.print(f"wrote {recording.path}")
    if spawn and not recording.spawned:
        out.print(f"no rerun viewer or display here: open it with `rerun {recording.path}`")


def plot(
    data_dir: Path,
    name: str,
    out_dir: Path,
    where: str | None,
    out: Console,
    studies: dict[str, str] | None = None,
) -> None:
    from pipeline.outputs.figures import plot as draw

    if where is not None:
        sandbox.check_expression(where, "--where")
    check_study_map(readable_store(data_dir), studies)
    created = _new_folders(out_dir)
    target = outputs.check_directory(out_dir, "--out directory")
    try:
        with _figure_bar(name) as step:
            result = draw(data_dir, name, target, where=where, progress=step, studies=studies)
    except BaseException:
        _remove_empty(created)  # a failed plot leaves no folder behind
        raise
    for path in result.paths:
        out.print(f"wrote {path}")
    for figure, why in result.skipped:
        out.print(f"skipped {figure}: {why}", highlight=False, markup=False)


def report(
    data_dir: Path,
    out_file: Path,
    where: str | None,
    out: Console,
    studies: dict[str, str] | None = None,
    figures: bool = True,
) -> None:
    from pipeline.outputs.report import write_report

    if where is not None:
        sandbox.check_expression(where, "--where")
    check_study_map(readable_store(data_dir), studies)
    target = outputs.check_target(out_file, "report")
    bar = _figure_bar("all") if figures else nullcontext(None)
    with bar as step:
        path = write_report(
            readable_store(data_dir), target, where=where, progress=step, studies=studies,
            figures=figures,
        )  # fmt: skip
    out.print(f"wrote {path}")


def _new_folders(path: Path) -> list[Path]:
    """The folders that creating ``path`` would create, deepest first."""
    folder = Path(path).expanduser().absolute()
    out = []
    while not folder.exists() and folder != folder.parent:
        out.append(folder)
        folder = folder.parent
    return out


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:
        try:
            folder.rmdir()  # only if empty
        except OSError:
            return


@contextmanager
def _figure_bar(name: str) -> Any:
    """A progress bar over the figures being drawn (one step each)."""
    from pipeline.outputs.figures import FIGURES

    with progress_bar(Console(stderr=True)) as bar:
        task = bar.add_task("figures", total=len(FIGURES) if name == "all" else 1, label="")

        def step(figure: str) -> None:
            bar.update(task, advance=1, label=figure)

        yield step
