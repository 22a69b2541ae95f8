"""The commands that simulate: ``run micro|macro|sumo``, ``sweep`` and ``reproduce``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pyarrow as pa
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from pipeline.analysis import tables
from pipeline.analysis.paired import VERDICT_BRIEF_COLUMNS
from pipeline.commands import reproduce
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
    render_tables,
)
from pipeline.run.runner import build_config, run_batch
from pipeline.sql.loader import run_sql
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
    return _stored(data_dir, run_batch(data_dir, "micro", config))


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
    table = run_sql(
        con,
        """select t.run_id, t.route, t.vtype, t.n_departed, t.n_arrived,
                  t.mean_travel_time_s, t.mean_insertion_delay_s,
                  (select count(*) from events e join vehicle_trips v
                     on v.run_id = e.run_id and v.veh_id = e.veh_id
                     where e.run_id = t.run_id and e.kind = 'teleport'
                       and t.route in ('all', v.route) and t.vtype in ('all', v.vtype))
                     as teleports,
                  (select count(*) from events e join vehicle_trips v
                     on v.run_id = e.run_id and v.veh_id = e.veh_id
                     where e.run_id = t.run_id and e.kind = 'collision'
                       and t.route in ('all', v.route) and t.vtype in ('all', v.vtype))
                     as collisions
           from run_travel_times t
           where t.route in ('A', 'B', 'all')
           order by t.run_id, t.route, t.vtype""",
    )
    # teleports and collisions: of the row's vehicles (a collision counts for its collider)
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
        "verdicts": "Verdicts on the paper's travel-time claims (each piece of evidence) with "
        "power: mdd_s detectable at n (80 %, paired t), the paper's difference, the seeds it "
        "needs, TOST p at ± the paper's difference",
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
        tables["verdicts"] = tables["verdicts"].select(list(VERDICT_BRIEF_COLUMNS))
    render_tables(tables, fmt, console=out, titles=titles, limit=None)
    if fmt == "table":
        out.print(
            "Raw SUMO numbers: the paper's published table was linearly rescaled "
            "(pipeline/errata.md); expect its trends, not its values. See docs/sumo.md."
        )
