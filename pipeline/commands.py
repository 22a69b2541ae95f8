"""What each CLI command does, one function per command, so that cli.py stays flags-only."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from pipeline import reproduce
from pipeline.catalog import open_catalog
from pipeline.errors import AcclabError
from pipeline.present import check_format, render
from pipeline.queries import metric_sql, run_metric, run_sql, sql_file
from pipeline.runner import build_config, run_batch
from pipeline.store import BatchInfo

_STEPS_RE = re.compile(r"^(all|none|every=([1-9][0-9]*))$")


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


def run_micro(
    data_dir: Path,
    flags: dict[str, Any],
    classes: dict[str, tuple[float | None, float | None]],
    steps: str | None,
    config_file: Path | None,
) -> RunSummary:
    overrides = dict(flags)
    overrides["record_every"] = parse_steps(steps)
    for name, (tau, g_min) in classes.items():
        if tau is not None or g_min is not None:
            from simulators.micro.config import MicroConfig

            default = MicroConfig.model_fields[name].default
            overrides[name] = {
                "tau_s": default.tau_s if tau is None else tau,
                "g_min_m": default.g_min_m if g_min is None else g_min,
            }
    config = build_config("micro", overrides, config_file)
    return _stored(data_dir, run_batch(data_dir, "micro", config))


def _stored(data_dir: Path, info: BatchInfo) -> RunSummary:
    con = open_catalog(data_dir, where=f"batch_id = '{info.batch_id}'")
    return RunSummary(info, run_metric(con, "throughput"))


def show_run_summary(summary: RunSummary, fmt: str, out: Console) -> None:
    check_format(fmt)
    info = summary.batch
    if fmt == "table":
        state = "already in the store" if info.cached else f"simulated in {info.wall_s:.2f} s"
        out.print(
            f"batch [bold]{info.batch_id}[/bold]: {len(info.run_ids)} run(s), {state}; "
            f"{info.rows.get('steps', 0)} step rows, {info.rows.get('events', 0)} events"
        )
    table = summary.throughput
    if fmt == "table" and table.num_rows > 20:
        out.print(f"(first 20 of {table.num_rows} rows; `acclab analyze throughput` for all)")
        table = table.slice(0, 20)
    render(table, fmt, title="vehicles through each detector", console=out)


def reproduce_throughput(data_dir: Path, fmt: str, out: Console, err: Console) -> None:
    check_format(fmt)
    configs = reproduce.table3_configs()
    with progress_bar(err) as bar:
        task = bar.add_task("Table 3", total=len(configs), label="")

        def step(label: str) -> None:
            bar.update(task, advance=1, label=label)

        table = reproduce.reproduce_throughput(data_dir, progress=step)
    render(table, fmt, title="Table 3: vehicles through the first signal in 60 s", console=out)
    if fmt == "table":
        matches = sum(table.column("match").to_pylist())
        out.print(
            f"{matches} of {table.num_rows} cells equal the paper. "
            "Gipps, red light, a_max 1.5 gives 21 where the paper prints 22: the 22nd "
            "vehicle crosses after 60 s (first_after_window_s), as NOTES.md found with "
            "the authors' own code."
        )


def _selection(where: str | None, run_ids: list[str] | None) -> str | None:
    parts = []
    if where:
        parts.append(f"({where})")
    if run_ids:
        listed = ", ".join("'" + r.replace("'", "''") + "'" for r in run_ids)
        parts.append(f"run_id in ({listed})")
    return " and ".join(parts) or None


def _check_runs_exist(con: Any, run_ids: list[str] | None) -> None:
    if not run_ids:
        return
    found = {r for (r,) in con.execute("select run_id from _all_runs").fetchall()}
    missing = [r for r in run_ids if r not in found]
    if missing:
        raise AcclabError(f"no run {missing[0]!r} in the store (see `acclab runs`)")


def analyze(
    data_dir: Path,
    metric: str,
    where: str | None,
    run_ids: list[str] | None,
    fmt: str,
    out: Console,
    variables: dict[str, object] | None = None,
) -> None:
    check_format(fmt)
    metric_sql(metric)  # unknown metric: fail before opening anything
    con = open_catalog(data_dir, where=_selection(where, run_ids))
    _check_runs_exist(con, run_ids)
    render(run_metric(con, metric, variables=variables), fmt, title=metric, console=out)


def sql(
    data_dir: Path,
    query: str | None,
    file: Path | None,
    where: str | None,
    fmt: str,
    out: Console,
) -> None:
    check_format(fmt)
    if (query is None) == (file is None):
        raise AcclabError("give either a query or --file, not both or neither")
    text = query if query is not None else sql_file(file)  # type: ignore[arg-type]
    if not text.strip():
        raise AcclabError("the query is empty")
    con = open_catalog(data_dir, where=where)
    render(run_sql(con, text), fmt, console=out)


def list_runs(data_dir: Path, where: str | None, limit: int, fmt: str, out: Console) -> None:
    check_format(fmt)
    if limit < 1:
        raise AcclabError("--limit must be at least 1")
    con = open_catalog(data_dir, where=where)
    table = run_sql(
        con,
        f"""select run_id, simulator, experiment, model, a_max, kind, share, placement,
                   case when length(pattern) > 24 then pattern[1:24] || '...' else pattern end
                       as pattern,
                   seed, replicate, sweep_id, created_at
            from runs order by created_at, run_id limit {int(limit)}""",
    )
    total = run_sql(con, "select count(*) as n from runs").column("n")[0].as_py()
    render(table, fmt, title=f"runs ({total} in the catalog)", console=out)
