"""The controller-log commands: ``acclab import hires`` and ``acclab plot pcd``."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console

from pipeline.commands.common import catalog, progress_bar, writable_store
from pipeline.errors import AcclabError
from pipeline.ingest.hires import ImportedLog, import_hires
from pipeline.outputs import pcd as pcd_figure


def import_log(
    data_dir: Path, events: Path, config: Path | None, out: Console, err: Console
) -> ImportedLog:
    """Import a controller log with a progress bar (on stderr) and print what was stored."""
    folder = writable_store(data_dir)
    for path, what in ((events, "EVENTS"), (config, "CONFIG")):
        if path is not None and path.is_dir():
            raise AcclabError(f"{what} {path} is a directory, not a file")
    with progress_bar(err) as bar:
        task = bar.add_task("import", total=1, label="")

        def seen(what: str, done: int, total: int) -> None:
            bar.update(task, completed=done, total=total, description=what,
                       label=f"{done:,} events" if what == "importing" else "")  # fmt: skip

        imported = import_hires(folder, events, config, progress=seen)
    for batch, device in zip(imported.batches, imported.devices, strict=True):
        state = "already stored" if batch.cached else "stored"
        out.print(
            f"device {device}: {batch.rows['events']:,} events {state} as batch "
            f"{batch.batch_id} (run {batch.run_ids[0]})",
            highlight=False,
        )
    ids = ", ".join(f"'{b.batch_id}'" for b in imported.batches[:4])
    more = " ..." if len(imported.batches) > 4 else ""
    out.print(f'select them with --where "batch_id in ({ids}{more})"', highlight=False)
    return imported


def plot_pcd(
    data_dir: Path,
    out_file: Path,
    device: str,
    phase: int,
    run_ids: list[str] | None,
    study: str | None,
    out: Console,
) -> Path:
    """The Purdue Coordination Diagram of one phase of one device (one run, or the runs of a
    study, each its own panel row)."""
    con = catalog(data_dir, run_ids=run_ids or None, study=study, notice=None)
    path = pcd_figure.draw(con, out_file, device=device, phase=phase)
    out.print(f"wrote {path}", highlight=False)
    return path
