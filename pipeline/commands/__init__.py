"""What each CLI command does, one function per command, so that cli.py stays flags-only."""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import duckdb
import pyarrow as pa
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from pipeline.analysis import tables
from pipeline.commands import reproduce
from pipeline.errors import AcclabError
from pipeline.outputs import files as outputs
from pipeline.outputs.present import (
    DEFAULT_LIMIT,
    MORE_HINT,
    check_format,
    render,
    render_tables,
    write_csv,
    write_json,
)
from pipeline.run.runner import build_config, run_batch
from pipeline.sql import sandbox
from pipeline.sql.catalog import ensure_views, open_catalog
from pipeline.sql.loader import metric_sql, run_metric, run_sql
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
    """The absolute data directory of a command that writes batches, checked before any
    work and without leaving anything behind: not a file, its ``store`` not a file, and a
    file can be created in the store (or, when it does not exist yet, in its nearest
    existing ancestor). Tests run as root, where permission bits never refuse: they make
    these paths files, or use a read-only file system such as /proc."""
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
    try:
        outputs.check_target(nearest / ".acclab-probe", "store file")
    except AcclabError:
        raise AcclabError(f"cannot write the store {root}: {nearest} is not writable") from None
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
    connection locked (pipeline.sandbox.lock_down; a no-op when open_catalog has locked it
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


def run_micro(
    data_dir: Path,
    flags: dict[str, Any],
    classes: dict[str, tuple[float | None, float | None]],
    steps: str | None,
    config_file: Path | None,
) -> RunSummary:
    writable_store(data_dir)
    overrides = dict(flags)
    overrides["record_every"] = parse_steps(steps)
    if overrides.get("pattern") is not None and overrides.get("placement") is None:
        overrides["placement"] = "pattern"  # a pattern implies the pattern placement
    for name, (tau, g_min) in classes.items():
        if tau is not None or g_min is not None:
            from pipeline.run.engines import MicroConfig

            default = MicroConfig.model_fields[name].default
            overrides[name] = {
                "tau_s": default.tau_s if tau is None else tau,
                "g_min_m": default.g_min_m if g_min is None else g_min,
            }
    config = build_config("micro", overrides, _config_file(config_file))
    pattern = getattr(config, "pattern", None)
    if pattern is not None and len(pattern) > config.n_vehicles:
        raise AcclabError(
            f"the pattern has {len(pattern)} vehicles but the queue {config.n_vehicles}: "
            f"give --vehicles {len(pattern)} or a shorter pattern (it is tiled, never cut)"
        )
    return _stored(data_dir, run_batch(data_dir, "micro", config))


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
    con = catalog(data_dir, f"batch_id = '{info.batch_id}'")
    return RunSummary(info, run_metric(con, metric))


def show_run_summary(summary: RunSummary, fmt: str, out: Console) -> None:
    check_format(fmt)
    info = summary.batch
    for warning in info.warnings:  # on stderr: stdout may be JSON or CSV
        Console(stderr=True).print(f"[yellow]warning:[/yellow] {escape(warning)}", highlight=False)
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


def reproduce_throughput(data_dir: Path, fmt: str, out: Console, err: Console) -> None:
    check_format(fmt)
    writable_store(data_dir)
    configs = reproduce.table3_configs()
    with progress_bar(err) as bar:
        task = bar.add_task("Table 3", total=len(configs), label="")

        def step(label: str) -> None:
            bar.update(task, advance=1, label=label)

        table = reproduce.reproduce_throughput(data_dir, progress=step)
    render(
        table, fmt, title="Table 3: vehicles through the first signal in 60 s", console=out,
        limit=None,
    )  # fmt: skip
    if fmt == "table":
        out.print(tables.table3_note(table), highlight=False)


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
    limit: int | None = 50,
    study: str | None = None,
) -> None:
    check_format(fmt)
    metric_sql(metric)  # unknown metric: fail before opening anything
    sandbox.check_variables(variables, metric)
    con = catalog(data_dir, where, run_ids=run_ids, study=study)
    table = run_metric(con, metric, variables=variables)
    render(table, fmt, title=metric, console=out, limit=limit)
    if fmt == "table":
        from pipeline.analysis.analytics import configuration_note

        note = configuration_note(con, table)
        if note:
            out.print(note, highlight=False, markup=False)


_OUT_SUFFIXES = (".parquet", ".csv", ".json")


def sql(
    data_dir: Path,
    query: str | None,
    file: Path | None,
    where: str | None,
    fmt: str,
    out: Console,
    out_file: Path | None = None,
    limit: int | None = 50,
    study: str | None = None,
) -> None:
    """``acclab sql``: one SELECT on the sandboxed catalog, printed (a table cut at
    ``limit`` rows; CSV and JSON streamed whole) or written to ``out_file`` (by suffix)."""
    check_format(fmt)
    if (query is None) == (file is None):
        raise AcclabError("give either a query or --file, not both or neither")
    text = query if query is not None else _config_file(file, "SQL file").read_text()  # type: ignore[union-attr]
    sandbox.check_query(None, text)
    if out_file is not None:
        if out_file.suffix.lower() not in _OUT_SUFFIXES:
            raise AcclabError(f"--out {out_file}: name a .parquet, .csv or .json file")
        outputs.check_target(out_file, "--out")
    con = catalog(data_dir, where, study=study)
    sandbox.check_query(con, text)
    try:
        ensure_views(con, text)
        reader = con.sql(text).to_arrow_reader(65536)
        if out_file is None:
            render(
                reader, fmt, console=out, limit=limit,
                more_hint=f"{MORE_HINT}, --out FILE.parquet|.csv|.json to write them",
            )  # fmt: skip
            return
        rows = export(reader, out_file)
    except duckdb.Error as exc:
        raise AcclabError(f"SQL error: {' '.join(str(exc).split())}") from None
    out.print(f"wrote {rows} rows to {out_file}", highlight=False, markup=False)


def export(reader: pa.RecordBatchReader, out_file: Path) -> int:
    """Write every row of ``reader`` to ``out_file`` (.parquet, .csv or .json by suffix),
    atomically (pipeline.outputs); returns the number of rows."""
    import pyarrow.parquet as pq

    suffix = out_file.suffix.lower()
    with outputs.atomic_target(out_file, "--out") as tmp:
        if suffix == ".parquet":
            rows = 0
            with pq.ParquetWriter(tmp, reader.schema) as writer:
                for batch in reader:
                    writer.write_batch(batch)
                    rows += batch.num_rows
        else:
            with open(tmp, "w", encoding="utf-8", newline="") as f:
                rows = (write_csv if suffix == ".csv" else write_json)(reader, f)
    return rows


def list_runs(
    data_dir: Path,
    where: str | None,
    limit: int | None,
    fmt: str,
    out: Console,
    *,
    study: str | None = None,
    stale: bool = False,
) -> None:
    check_format(fmt)
    if limit is not None and limit < 1:
        raise AcclabError("--limit must be at least 1")
    if where is not None:
        sandbox.check_expression(where, "--where")
    if stale:
        stale_only = "batch_id in (select batch_id from batches where status = 'stale')"
        where = f"({where}) and {stale_only}" if where else stale_only
    con = catalog(data_dir, where, study=study, include_stale=stale, notice=None, checked=True)
    table = run_sql(
        con,
        """select run_id, simulator, experiment, model, a_max, kind, share, placement,
                   case when length(pattern) > 24 then pattern[1:24] || '...' else pattern end
                       as pattern,
                   seed, replicate, batch_id, sweep_id, created_at
            from runs order by created_at, run_id""",
    )
    total = run_sql(con, "select count(*) as n from _all_runs").column("n")[0].as_py()
    title = f"runs ({total} in the store)"
    if where is not None:
        title = f"runs ({table.num_rows} selected of {total} in the store)"
    render(table, fmt, title=title, console=out, limit=limit)
    if total == 0 and fmt == "table":
        out.print(
            f"no runs in {store_root(readable_store(data_dir))} yet: run a simulation, or "
            f"{_where_to_point()}",
            highlight=False,
            markup=False,
        )


# ---------------------------------------------------------------- sweeps and section 4


def _sweep_progress(bar: Progress, task: Any) -> Any:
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
    from pipeline.run.sweep import run_sweep, spec_from

    check_format(fmt)
    if workers is not None and workers < 1:
        raise AcclabError("--workers must be at least 1")
    check_repeated_axes(assignments)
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
    with sweep_bar(err) as bar:
        task = bar.add_task(spec.sweep_id, total=None, label="")
        result = run_sweep(
            data_dir, spec, workers=workers, scheduler=scheduler,
            progress=_sweep_progress(bar, task),
        )  # fmt: skip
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
    if spec.name:
        from pipeline.commands import reproduce
        from pipeline.store import studies

        studies.check_name(spec.name)
        roles = {
            b: ",".join(f"{k}={p[k]}" for k in spec.grid) or spec.name
            for p, b in zip(spec.points(), result.batch_ids, strict=True)
        }
        command = f"acclab sweep {simulator} ... --name {spec.name} (spec {spec.sweep_id})"
        reproduce.record_study(
            data_dir, spec.name, json.loads(spec.canonical_json()), None, command, roles
        )
    render(table, fmt, title="sweep", console=out)
    if fmt == "table":
        hint = f"--study {spec.name}" if spec.name else selection_hint(
            result.batch_ids, result.sweep_id
        )  # fmt: skip
        out.print(
            f"select its {len(result.run_ids)} runs with {hint}", highlight=False, markup=False
        )


def reproduce_penetration(
    data_dir: Path,
    orderings: int,
    seed: int,
    steps: str | None,
    workers: int | None,
    scheduler: str | None,
    fmt: str,
    out: Console,
    err: Console,
) -> None:
    check_format(fmt)
    if orderings < 1:
        raise AcclabError("--orderings must be at least 1")
    writable_store(data_dir)
    record_every = parse_steps(steps) or 0
    with sweep_bar(err) as bar:
        task = bar.add_task("penetration", total=None, label="")
        table = reproduce.reproduce_penetration(
            data_dir, orderings=orderings, seed=seed, record_every=record_every,
            workers=workers, scheduler=scheduler, progress=_sweep_progress(bar, task),
        )  # fmt: skip
    if fmt != "table":
        render(table, fmt, console=out)
        return
    show_penetration(table, out)


def show_penetration(table: pa.Table, out: Console) -> None:
    """One rich table per (experiment, kind): median [q1-q3] per model beside f(lambda)."""
    from rich.table import Table

    rows = table.to_pylist()
    groups: dict[tuple[str, str], dict[float, dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["experiment"], r["kind"]), {}).setdefault(r["share"], {})[
            r["model"]
        ] = r
    for (experiment, kind), by_share in groups.items():
        t = Table(
            title=escape(
                f"{experiment.replace('_', ' ')}, {kind.upper()}: vehicles through the first "
                "signal in 60 s, median [q1-q3] over orderings"
            ),
            header_style="bold",
        )
        t.add_column("share", justify="right")
        for model in reproduce.MODELS:
            t.add_column(model, justify="right")
        t.add_column("orderings", justify="right")
        t.add_column("equilibrium 60/theta", justify="right")
        if experiment == "red_light":
            t.add_column("link cap", justify="right")
        for share in sorted(by_share):
            cells = by_share[share]
            any_row = next(iter(cells.values()))
            line = [f"{share:.0%}"]
            for model in reproduce.MODELS:
                c = cells.get(model)
                line.append(escape(f"{c['median']:g} [{c['q1']:g}-{c['q3']:g}]") if c else "-")
            line.append(str(any_row["orderings"]))
            line.append(f"{any_row['equilibrium_vpm']:.1f}")
            if experiment == "red_light":
                line.append(f"{any_row['link_capacity_vpm']:.1f}")
            t.add_row(*line)
        out.print(t)
    seeds = sorted({s for r in rows for s in (r["seeds"] or "").split(",") if s})
    out.print(
        f"seed(s) {', '.join(seeds)}; orderings drawn independently with probability = share "
        "(the authors' method). The equilibrium curve is an upper bound: it gives every CACC "
        "vehicle CACC parameters (pipeline/errata.md)."
    )


def reproduce_ordering(
    data_dir: Path,
    orderings: int,
    seed: int,
    workers: int | None,
    scheduler: str | None,
    fmt: str,
    out: Console,
    err: Console,
) -> None:
    check_format(fmt)
    if orderings < 1:
        raise AcclabError("--orderings must be at least 1")
    writable_store(data_dir)
    with sweep_bar(err) as bar:
        task = bar.add_task("ordering", total=None, label="")
        table = reproduce.reproduce_ordering(
            data_dir, orderings=orderings, seed=seed, workers=workers, scheduler=scheduler,
            progress=_sweep_progress(bar, task),
        )  # fmt: skip
    render(
        table, fmt,
        title="Ordering: vehicles through the first signal in 60 s by placement of equipped "
        "vehicles (random: median of orderings)",
        console=out, limit=None,
    )  # fmt: skip
    if fmt == "table":
        rows = table.to_pylist()
        beats = [r["head25_beats_tail50"] for r in rows]
        cacc_gain = [r["interleave_gain_over_acc"] for r in rows if r["kind"] == "cacc"]
        out.print(
            f"25 % at the head beats 50 % at the tail in {sum(beats)} of {len(beats)} rows; "
            f"interleaved CACC gains {max(cacc_gain, default=0):g} vehicles at most over "
            "interleaved ACC (a CACC vehicle behind an ordinary one drives as ACC)."
        )


# ---------------------------------------------------------------- macro


def parse_sets(assignments: list[str] | None, option: str = "--set") -> dict[str, Any]:
    """``--set FIELD=VALUE`` pairs (VALUE read as JSON when it parses, else as text).
    A field given twice is refused (the last one would silently win)."""
    from pipeline.run.sweep import _value

    values: dict[str, Any] = {}
    for item in assignments or []:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise AcclabError(f"{option} takes FIELD=VALUE, not {item!r}")
        if key.strip() in values:
            raise AcclabError(f"{option} {key.strip()} is given twice: give it once")
        values[key.strip()] = _value(raw.strip())
    return values


def check_repeated_axes(assignments: list[str]) -> None:
    """``sweep --set FIELD=...`` twice for one field: refused (list every value once)."""
    seen: set[str] = set()
    for item in assignments:
        key = item.partition("=")[0].strip()
        if key in seen:
            raise AcclabError(
                f"--set {key} is given twice: list every value once (--set {key}=V1,V2,...)"
            )
        seen.add(key)


def run_macro(
    data_dir: Path,
    flags: dict[str, Any],
    sets: list[str] | None,
    paper_literal: bool,
    steps: str | None,
    config_file: Path | None,
) -> RunSummary:
    writable_store(data_dir)
    overrides: dict[str, Any] = {}
    if paper_literal:
        from pipeline.run.engines import paper_literal

        overrides.update(paper_literal())
    overrides.update({k: v for k, v in flags.items() if v is not None})
    overrides.update(parse_sets(sets))
    record_every = parse_steps(steps)
    if record_every is not None:
        overrides["record_every"] = record_every
    config = build_config("macro", overrides, _config_file(config_file))
    return _stored(data_dir, run_batch(data_dir, "macro", config))


def reproduce_macro(data_dir: Path, fmt: str, out: Console, err: Console) -> None:
    check_format(fmt)
    writable_store(data_dir)
    n = len(reproduce.macro_configs()) + 9
    with progress_bar(err) as bar:
        task = bar.add_task("macro vs micro", total=n, label="")
        table = reproduce.reproduce_macro(
            data_dir, progress=lambda label: bar.update(task, advance=1, label=label)
        )
    render(
        table, fmt,
        title="Red light: vehicles through the first signal in 60 s, micro vs macro",
        console=out, limit=None,
    )  # fmt: skip
    if fmt == "table":
        out.print(
            "macro_default: supply-limited flux, gap averaged with the next link's (the "
            "authors' code), upwind convection as printed; macro_paper_literal: the equations "
            "as printed (IIDM never leaves the jam). See docs/macro.md."
        )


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


def study_map(items: list[str] | None) -> dict[str, str] | None:
    """``--study NAME=ID`` pairs: read study ID where a figure or section reads NAME."""
    from pipeline.store.studies import check_name

    out: dict[str, str] = {}
    for item in items or []:
        name, sep, study_id = item.partition("=")
        if not sep or not name or not study_id:
            raise AcclabError(f"--study takes NAME=ID, not {item!r}")
        if name in out:
            raise AcclabError(f"--study {name} given twice")
        out[check_name(name)] = check_name(study_id)
    return out or None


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
    target = outputs.check_directory(out_dir, "--out directory")
    with _figure_bar(name) as step:
        result = draw(data_dir, name, target, where=where, progress=step, studies=studies)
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
) -> None:
    from pipeline.outputs.report import write_report

    if where is not None:
        sandbox.check_expression(where, "--where")
    target = outputs.check_target(out_file, "report")
    with _figure_bar("all") as step:
        path = write_report(
            readable_store(data_dir), target, where=where, progress=step, studies=studies
        )
    out.print(f"wrote {path}")


@contextmanager
def _figure_bar(name: str) -> Any:
    """A progress bar over the figures being drawn (one step each)."""
    from pipeline.outputs.figures import FIGURES

    with progress_bar(Console(stderr=True)) as bar:
        task = bar.add_task("figures", total=len(FIGURES) if name == "all" else 1, label="")

        def step(figure: str) -> None:
            bar.update(task, advance=1, label=figure)

        yield step


def analyze_topic(
    data_dir: Path,
    topic: str,
    where: str | None,
    run_ids: list[str] | None,
    fmt: str,
    out: Console,
    options: dict[str, Any] | None = None,
    limit: int | None = 50,
) -> None:
    """``acclab analyze discharge|fundamental|safety``: the topic's tables, one after another."""
    from pipeline.analysis import analytics

    check_format(fmt)
    functions = {
        "discharge": analytics.discharge,
        "fundamental": analytics.fundamental,
        "safety": analytics.safety,
    }
    con = catalog(data_dir, where, run_ids=run_ids)
    result = functions[topic](con, **(options or {}))
    tables = result if isinstance(result, dict) else {topic: result}
    if len(tables) == 1:
        render(next(iter(tables.values())), fmt, title=topic, console=out, limit=limit)
        return
    render_tables(tables, fmt, console=out, limit=limit)


def compare(
    data_dir: Path,
    a: str | None,
    b: str | None,
    run_a: list[str] | None,
    run_b: list[str] | None,
    fmt: str,
    out: Console,
    limit: int | None = 50,
) -> None:
    """``acclab compare``: two run selections side by side, difference b - a, Welch 95 % CI."""
    from pipeline.analysis.compare import compare_runs

    check_format(fmt)
    selection_a = run_a or a
    selection_b = run_b or b
    if not selection_a or not selection_b:
        raise AcclabError("give selection A (--a or --run-a) and selection B (--b or --run-b)")
    if not run_a and a is not None:
        sandbox.check_expression(a, "--a")
    if not run_b and b is not None:
        sandbox.check_expression(b, "--b")
    con = catalog(data_dir)
    table = compare_runs(con, selection_a, selection_b)
    render(table, fmt, title="compare: b - a, Welch 95 % CI", console=out, limit=limit)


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
            return run_batch(data_dir, "sumo", config)
        finally:
            sumo_run.PROGRESS = None


def run_sumo(
    data_dir: Path,
    flags: dict[str, Any],
    sets: list[str] | None,
    config_file: Path | None,
) -> RunSummary:
    overrides = {k: v for k, v in flags.items() if v is not None}
    links = overrides.get("platoon_links")
    if isinstance(links, str) and links not in ("base", "extra", "none", "auto"):
        overrides["platoon_links"] = [e.strip() for e in links.split(",") if e.strip()]
    scenario_dir = overrides.pop("scenario_dir", None)
    if scenario_dir is not None:
        overrides["scenario"] = scenario_path(Path(scenario_dir))
    overrides.update(parse_sets(sets))
    writable_store(data_dir)
    config = build_config("sumo", overrides, _config_file(config_file))
    info = _sumo_with_progress(data_dir, config)
    con = catalog(data_dir, f"batch_id = '{info.batch_id}'")
    table = run_sql(
        con,
        """select t.run_id, t.route, t.vtype, t.n_departed, t.n_arrived,
                  t.mean_travel_time_s, t.mean_insertion_delay_s,
                  (select count(*) from events e where e.run_id = t.run_id
                     and e.kind = 'teleport') as teleports,
                  (select count(*) from events e where e.run_id = t.run_id
                     and e.kind = 'collision') as collisions
           from run_travel_times t
           where t.route in ('A', 'B', 'all')
           order by t.run_id, t.route, t.vtype""",
    )
    return RunSummary(info, table, title="travel times (s) per route and vehicle type")


def reproduce_arterial(
    data_dir: Path,
    seeds: list[int],
    scenario_dir: Path | None,
    duration_s: float | None,
    workers: int | None,
    scheduler: str | None,
    fmt: str,
    out: Console,
    err: Console,
    options: dict[str, Any] | None = None,
    shares: list[float] | None = None,
) -> None:
    check_format(fmt)
    if len(seeds) < 1:
        raise AcclabError("give at least one --seed")
    if any(s < 0 for s in seeds):
        raise AcclabError(f"--seed must be 0 or more, not {min(seeds)}")
    if workers is not None and workers < 1:
        raise AcclabError("--workers must be at least 1")
    writable_store(data_dir)
    scenario = "arterial" if scenario_dir is None else scenario_path(scenario_dir)
    with sweep_bar(err) as bar:
        task = bar.add_task("arterial", total=None, label="")
        tables = reproduce.reproduce_arterial(
            data_dir, seeds=tuple(seeds), scenario=scenario, duration_s=duration_s,
            workers=workers, scheduler=scheduler, progress=_sweep_progress(bar, task),
            options=options or None, shares=tuple(shares or reproduce.ARTERIAL_SHARES),
        )  # fmt: skip
    titles = {
        "table6_travel_times": "Table 6: mean travel time (s) by route, class, ACC/CACC and "
        "share; *_delay_s: the wait to enter the network",
        "table7_platoon_links": "Table 7: CACC, platooning on the base (P) vs extra (P) links",
        "spread": "Seed-to-seed spread of the run means (all vehicles)",
        "bottleneck": "Bottleneck test: approaches whose queue is not served in every cycle",
        "paired": "Paired same-seed differences b - a (s), 95 % intervals: paired t and bootstrap",
        "verdicts": "Verdicts on the paper's travel-time claims (each piece of evidence)",
        "verdict_summary": "Verdicts on the paper's travel-time claims",
    }
    if fmt == "table":
        # the paired table is long: the key rows on screen, all of it with --format csv/json
        paired = tables["paired"]
        keep = [
            i for i, r in enumerate(paired.to_pylist())
            if r["class"] == "all" and r["comparison"] in ("cacc_vs_acc", "extra_vs_base")
        ]  # fmt: skip
        tables = {**tables, "paired": paired.take(keep)}
        tables.pop("verdicts")
    render_tables(tables, fmt, console=out, titles=titles, limit=None)
    if fmt == "table":
        out.print(
            "Raw SUMO numbers: the paper's published table was linearly rescaled "
            "(pipeline/errata.md); expect its trends, not its values. See docs/sumo.md."
        )


# ---------------------------------------------------------------- the store


def list_studies(data_dir: Path, fmt: str, out: Console) -> None:
    """Every study record with its size and whether it can be read now."""
    from pipeline.sql.catalog import study_status
    from pipeline.store import index, studies
    from pipeline.store.store import require_data_dir

    check_format(fmt)
    require_data_dir(data_dir)
    state = index.scan(data_dir)
    n_runs = {}
    for batch_id in state.runs.column("batch_id").to_pylist():
        n_runs[batch_id] = n_runs.get(batch_id, 0) + 1
    rows = []
    for record in studies.all_studies(data_dir):
        status = study_status(data_dir, record.study_id, state)
        rows.append(
            {
                "study": record.study_id,
                "batches": len(record.roles),
                "runs": sum(n_runs.get(b, 0) for b in record.batch_ids),
                "status": "ready" if status.ready
                else f"{len(status.stale)} stale, {len(status.missing)} missing",
                "created_at": record.created_at,
                "command": record.command,
            }
        )  # fmt: skip
    schema = pa.schema(
        [(n, pa.int64() if n in ("batches", "runs") else pa.string())
         for n in ("study", "batches", "runs", "status", "created_at", "command")]
    )  # fmt: skip
    render(pa.Table.from_pylist(rows, schema=schema), fmt, title="studies", console=out)


def verify(data_dir: Path, out: Console) -> None:
    """SHA-256 of every file of every batch; quarantine what fails. Exit 2 if any failed."""
    from pipeline.store import store

    store.require_data_dir(data_dir)
    batches = store.complete_batches(data_dir)
    failed = []
    with progress_bar(Console(stderr=True)) as bar:
        task = bar.add_task("verify", total=len(batches), label="")
        for path in batches:
            problem = store.verify_batch(path, deep=True)
            if problem:
                store.quarantine(data_dir, path, problem)
                failed.append((path.name, problem))
            bar.update(task, advance=1, label=path.name)
    for batch_id, problem in failed:
        out.print(f"quarantined {batch_id}: {problem}", highlight=False, markup=False)
    out.print(f"{len(batches) - len(failed)} of {len(batches)} batches verified")
    if failed:
        raise AcclabError(
            f"{len(failed)} batch(es) failed verification and were set aside in "
            "store/.quarantine; re-running their studies recomputes them"
        )


def prune(data_dir: Path, stale: bool, out: Console) -> None:
    from pipeline.store import index, store

    if not stale:
        raise AcclabError("say what to remove: --stale (the batches computed by other code)")
    store.require_data_dir(data_dir)
    doomed = [b.batch_id for b in index.scan(data_dir).stale]
    removed = store.prune(data_dir, doomed)
    out.print(f"removed {removed} stale batch(es)")
