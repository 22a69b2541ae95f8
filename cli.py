"""acclab command line: thin wrappers that parse flags, call one pipeline function, print.

Every user error (bad value, unknown model, malformed SQL, missing run, an unknown option or
a value not among the choices) is one line on stderr and exit code 2, with nothing written:
every command runs inside the one guard (``guard``, applied by the root group ``Guarded``),
so no command catches errors itself. Choices are str enums built from the one home of
their values (formats, simulators, metrics, figures); config fields are not flags but
``--set FIELD=VALUE`` (``pipeline.run.assignments``), listed under each run command's
--help from the simulator's pydantic config.
"""

from __future__ import annotations

import os
import signal
import sys
import threading


def _interrupted_while_starting(signum: int, frame: object) -> None:
    sys.stderr.write("interrupted (SIGINT)\n")
    os._exit(130)


# Ctrl-C while the libraries below load (a second or more) is one line and exit 130 too;
# a SIGINT ignored by whoever started us (nohup, a shell's background job) stays ignored
_STARTING = (
    threading.current_thread() is threading.main_thread()
    and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN
)
_PREVIOUS_SIGINT = signal.signal(signal.SIGINT, _interrupted_while_starting) if _STARTING else None

import contextlib  # noqa: E402
import enum  # noqa: E402
import traceback  # noqa: E402
from collections.abc import Callable, Iterator  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Annotated, Any  # noqa: E402

import duckdb  # noqa: E402
import typer  # noqa: E402
from rich.console import Console  # noqa: E402
from typer.core import TyperCommand, TyperGroup  # noqa: E402

try:  # typer 0.2x carries its own click
    from typer._click import exceptions as click_errors
except ImportError:  # pragma: no cover - an older typer on the real click
    from click import exceptions as click_errors  # type: ignore[no-redef]

from pipeline import commands  # noqa: E402
from pipeline.analysis import paper  # noqa: E402
from pipeline.commands.fields import fields_help  # noqa: E402
from pipeline.errors import AcclabError, one_line  # noqa: E402
from pipeline.outputs.files import protect as protect_store  # noqa: E402
from pipeline.outputs.present import FORMATS  # noqa: E402
from pipeline.run.engines import SIMULATOR_NAMES  # noqa: E402
from pipeline.run.sweep import SweepInterrupted  # noqa: E402
from pipeline.sql import sandbox  # noqa: E402
from pipeline.sql.loader import is_view, metric_names  # noqa: E402
from pipeline.store.store import store_root  # noqa: E402
from pipeline.studies.arterial import SEEDS as ARTERIAL_SEEDS  # noqa: E402


def _internal_error(exc: BaseException, debug: bool) -> None:
    if debug:
        traceback.print_exception(exc)
    hint = "" if debug else " (acclab --debug ... prints the traceback)"
    typer.echo(f"internal error: {type(exc).__name__}: {one_line(exc)}{hint}", err=True)


_INTERRUPTED_SAID: list[bool] = []  # not empty once a command's interruption has been said


@contextlib.contextmanager
def guard(debug: Callable[[], bool] = lambda: False) -> Iterator[None]:
    """The one error guard of every command (the root group runs each command inside it).

    AcclabError, ValueError (pydantic's ValidationError is one), a DuckDB error and an
    OSError naming a path (a file missing, a directory where a file was expected, no
    permission) become one stderr line and exit 2; a sweep stopped by a signal its one line
    and exit 128 + signal (130 SIGINT, 143 SIGTERM); SIGINT anywhere else (whatever it
    became on its way up: KeyboardInterrupt, DuckDB's InterruptException, an "SQL error")
    one line and exit 130; any other exception one line naming it and exit 1, with the
    traceback only under ``acclab --debug``. A broken pipe (``acclab sql ... | head``) is
    left to typer, which exits 1 quietly.
    """
    try:
        yield
    except SweepInterrupted as exc:  # SIGINT/SIGTERM during a sweep: 130 / 143
        typer.echo(str(exc), err=True)
        _INTERRUPTED_SAID.append(True)
        raise typer.Exit(exc.exit_code) from None
    except (click_errors.ClickException, typer.Exit, typer.Abort, SystemExit):
        raise
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt) or sandbox.sigint_seen():
            typer.echo("interrupted (SIGINT)", err=True)
            _INTERRUPTED_SAID.append(True)
            raise typer.Exit(130) from None
        if isinstance(exc, AcclabError):
            typer.echo(f"error: {' '.join(str(exc).split())}", err=True)
            raise typer.Exit(2) from None
        if isinstance(exc, (ValueError, duckdb.Error)):
            typer.echo(f"error: {one_line(exc)}", err=True)
            raise typer.Exit(2) from None
        if isinstance(exc, BrokenPipeError):
            raise
        if isinstance(exc, OSError) and exc.filename is not None:
            typer.echo(f"error: {exc.strerror or exc}: {exc.filename}", err=True)
            raise typer.Exit(2) from None
        if not isinstance(exc, Exception):  # GeneratorExit and the like: not ours to name
            raise
        _internal_error(exc, debug())
        raise typer.Exit(1) from None


class Guarded(TyperGroup):
    """The root group: every command runs inside :func:`guard`, and a usage error (an
    unknown option, a value not among the choices) is one stderr line and exit 2 too.
    SIGINT is noted (pipeline.sql.sandbox.watch_sigint) for as long as the command runs."""

    def invoke(self, ctx: typer.Context) -> Any:
        with guard(debug=lambda: bool(getattr(ctx.obj, "debug", False))):
            _started()  # from here a SIGINT is the guard's to answer
            return super().invoke(ctx)

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        sandbox.watch_sigint()
        _INTERRUPTED_SAID.clear()
        try:
            code = super().main(*args, standalone_mode=False, **kwargs)
            if code == 130 and not _INTERRUPTED_SAID:  # typer's silent answer to a late Ctrl-C
                typer.echo("interrupted (SIGINT)", err=True)
        except click_errors.NoArgsIsHelpError as exc:
            exc.show()
            code = exc.exit_code
        except click_errors.ClickException as exc:  # a usage error: unknown option, bad choice
            message = " ".join(exc.format_message().split()).replace("Value error, ", "")
            typer.echo(f"error: {message}", err=True)
            code = exc.exit_code
        except typer.Abort:  # click's answer to a KeyboardInterrupt outside a command
            interrupted = sandbox.sigint_seen()
            typer.echo("interrupted (SIGINT)" if interrupted else "aborted", err=True)
            code = 130 if interrupted else 1
        finally:
            sandbox.unwatch_sigint()
        if not standalone_mode:
            return code
        sys.exit(code if isinstance(code, int) else 0)


def _choices(name: str, values: Any) -> Any:
    """A str-valued enum of ``values`` (typer lists them in --help and checks them)."""
    return enum.StrEnum(name, [(v, v) for v in values])


def _plain(value: Any) -> Any:
    """An enum member as its text (the commands take plain strings)."""
    return value.value if isinstance(value, enum.Enum) else value


# the choices of the CLI, each from the one home of its values
Format = _choices("Format", FORMATS)  # pipeline.outputs.present.FORMATS
Simulator = _choices("Simulator", SIMULATOR_NAMES)  # pipeline.run.runner.SIMULATORS
# the views of queries/final and queries/intermediate (an analysis, such as compare, is no
# table of its own: `acclab compare` runs it)
Metric = _choices("Metric", [n for n in metric_names() if is_view(n)])


def _figure_names() -> list[str]:
    from pipeline.outputs.figures import figure_names

    return [*figure_names(), "all"]


# pipeline.outputs.figures.FIGURES, all, and the Purdue Coordination Diagram of one phase
Figure = _choices("Figure", [*_figure_names(), "pcd"])

app = typer.Typer(
    name="acclab",
    help="How much do ACC, CACC and platooning raise the throughput of signalized "
    "intersections? Run experiments, then query what happened with SQL.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    cls=Guarded,
)
run_app = typer.Typer(help="Run one simulation batch and store it.", no_args_is_help=True)
reproduce_app = typer.Typer(help="Reproduce the paper's tables.", no_args_is_help=True)
analyze_app = typer.Typer(
    help="Metric tables over stored runs (SQL in queries/final).", no_args_is_help=True
)
app.add_typer(run_app, name="run")
app.add_typer(reproduce_app, name="reproduce")
app.add_typer(analyze_app, name="analyze")
import_app = typer.Typer(help="Import logs that no simulator wrote.", no_args_is_help=True)
app.add_typer(import_app, name="import")

out = Console(soft_wrap=False, width=200)
err = Console(stderr=True)


def config_help(simulator: str) -> type[TyperCommand]:
    """A command class whose --help ends with every config field of ``simulator`` (read
    from its pydantic model only when --help is asked: SUMO's config is slow to import)."""

    class WithFields(TyperCommand):
        @property  # type: ignore[override]
        def epilog(self) -> str:
            return fields_help(simulator)

        @epilog.setter
        def epilog(self, value: str | None) -> None:
            pass

    return WithFields


@dataclass
class State:
    data_dir: Path = Path("data")
    debug: bool = False


def data_dir(ctx: typer.Context) -> Path:
    return ctx.find_root().obj.data_dir if ctx.find_root().obj else Path("data")


DataDirOpt = Annotated[
    Path,
    typer.Option(
        "--data-dir",
        envvar="ACCLAB_DATA",
        help="Where the store lives (runs are written to DATA_DIR/store).",
    ),
]
FormatOpt = Annotated[
    Format,
    typer.Option(
        "--format",
        "-f",
        help="csv and json print every row.",
        case_sensitive=False,
        callback=_plain,
    ),
]
LimitOpt = Annotated[
    int | None, typer.Option("--limit", help="Most rows a table shows.", show_default="50")
]
AllOpt = Annotated[bool, typer.Option("--all", help="Show every row of a table.")]
WhereOpt = Annotated[
    str | None,
    typer.Option("--where", help="SQL predicate on the runs view, e.g. \"model = 'iidm'\"."),
]
OrderingsOpt = Annotated[int, typer.Option(help="Random orderings per case.")]
SeedOpt = Annotated[int, typer.Option(help="Seed of the orderings.")]
WorkersOpt = Annotated[
    int | None,
    typer.Option(help="Local worker processes (default: $ACCLAB_WORKERS, else all cores)."),
]
SchedulerOpt = Annotated[
    str | None, typer.Option(help="Dask scheduler address, e.g. tcp://HOST:8786.")
]
StudyOpt = Annotated[
    str | None,
    typer.Option("--study", help="Only the runs of this study (`acclab studies` lists them)."),
]
RunIdsOpt = Annotated[
    list[str] | None, typer.Option("--run", help="Restrict to these run ids (repeatable).")
]
StudyMapOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--study",
        help="NAME=ID: read study ID (from `acclab studies`) in place of study NAME, e.g. "
        "arterial=arterial-north_bethesda-repaired-<hash>; repeatable.",
    ),
]


@app.callback()
def main_options(
    ctx: typer.Context,
    data_dir_opt: DataDirOpt = Path("data"),
    debug: Annotated[
        bool, typer.Option("--debug", help="Print the traceback of an unexpected error.")
    ] = False,
) -> None:
    """acclab: ACC/CACC throughput lab."""
    ctx.obj = State(data_dir=data_dir_opt, debug=debug)
    protect_store(store_root(data_dir_opt))  # no --out of any command writes into the store


# ---------------------------------------------------------------- run


# The flags of every run command: the fields all three configs have (seed, replicates,
# duration_s), the input files (--config, and SUMO's --scenario), --set for every other
# field (listed with its type and default at the end of --help) and --format; --steps
# where the config has record_every (micro and macro), --paper-literal for the macro
# model's preset.
SetOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="FIELD=VALUE",
        help="Any config field listed below (repeatable; FIELD.SUB for a sub-field).",
    ),
]
RunSeedOpt = Annotated[int | None, typer.Option("--seed", help="Config field seed.")]
ReplicatesOpt = Annotated[
    int | None, typer.Option("--replicates", help="Config field replicates (runs in the batch).")
]
DurationOpt = Annotated[
    float | None, typer.Option("--duration", help="Config field duration_s, s.")
]
ConfigOpt = Annotated[
    Path | None, typer.Option("--config", help="TOML file of config values (the field names).")
]
StepsOpt = Annotated[
    str | None,
    typer.Option(help="Steps log: all, none or every=N (config field record_every)."),
]


def run_values(
    seed: int | None, replicates: int | None, duration: float | None, sets: list[str] | None
) -> dict[str, Any]:
    """The common flags and the --set values as one set of config values (a field given
    both ways is refused)."""
    return commands.merge_flags(
        {"seed": seed, "replicates": replicates, "duration_s": duration},
        commands.parse_sets(sets),
    )


@run_app.command("micro", cls=config_help("micro"))
def run_micro(
    ctx: typer.Context,
    sets: SetOpt = None,
    seed: RunSeedOpt = None,
    replicates: ReplicatesOpt = None,
    duration: DurationOpt = None,
    steps: StepsOpt = None,
    config: ConfigOpt = None,
    fmt: FormatOpt = Format.table,
) -> None:
    """Run the car-following experiment (paper sections 2 and 4) and store it.

    Example: acclab run micro --set model=gipps --set experiment=free_road --set
    a_max_mps2=2.5 --set acc.tau_s=1.0 (a pattern implies placement=pattern).
    """
    values = run_values(seed, replicates, duration, sets)
    summary = commands.run_micro(data_dir(ctx), values, steps, config)
    commands.show_run_summary(summary, fmt, out)


@run_app.command("macro", cls=config_help("macro"))
def run_macro(
    ctx: typer.Context,
    sets: SetOpt = None,
    seed: RunSeedOpt = None,
    replicates: ReplicatesOpt = None,
    duration: DurationOpt = None,
    paper_literal: Annotated[
        bool, typer.Option(help="The equations exactly as printed (every choice; --set wins).")
    ] = False,
    steps: Annotated[
        str | None, typer.Option(help="Links log: all, none or every=N (field record_every).")
    ] = None,
    config: ConfigOpt = None,
    fmt: FormatOpt = Format.table,
) -> None:
    """Run the macroscopic model (paper section 3) and store it (docs/macro.md).

    Example: acclab run macro --set model=iidm --set flux=paper --set convection=downwind.
    """
    values = run_values(seed, replicates, duration, sets)
    summary = commands.run_macro(data_dir(ctx), values, paper_literal, steps, config)
    commands.show_run_summary(summary, fmt, out)


@run_app.command("sumo", cls=config_help("sumo"))
def run_sumo(
    ctx: typer.Context,
    scenario_dir: Annotated[
        Path | None,
        typer.Option(
            "--scenario",
            "--scenario-dir",
            help="A SUMO scenario: a .sumocfg file, or a directory with net, flows and turns "
            "files (config field scenario); default: the generated arterial.",
        ),
    ] = None,
    sets: SetOpt = None,
    seed: RunSeedOpt = None,
    replicates: ReplicatesOpt = None,
    duration: DurationOpt = None,
    config: ConfigOpt = None,
    fmt: FormatOpt = Format.table,
) -> None:
    """Run the SUMO arterial (or --scenario) with the platoon manager and store it.

    Example: acclab run sumo --set share=0.5 --set kind=cacc --set platoon_links=extra.
    """
    values = run_values(seed, replicates, duration, sets)
    summary = commands.run_sumo(data_dir(ctx), values, scenario_dir, config)
    commands.show_run_summary(summary, fmt, out)


# ---------------------------------------------------------------- reproduce


@reproduce_app.command("throughput")
def reproduce_throughput(ctx: typer.Context, fmt: FormatOpt = Format.table) -> None:
    """The paper's Table 3: 3 models x 2 experiments x 3 a_max (pipeline/studies/table3.py)."""
    commands.reproduce(data_dir(ctx), "table3", fmt, out, err)


# ---------------------------------------------------------------- analyze / sql / runs


@analyze_app.command("throughput")
def analyze_throughput(
    ctx: typer.Context,
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    study: StudyOpt = None,
    fmt: FormatOpt = Format.table,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
) -> None:
    """Vehicles through each detector within the counting window, per run."""
    rows = commands.check_limit(limit, show_all)
    commands.analyze(data_dir(ctx), "throughput", where, run, fmt, out, limit=rows, study=study)


@analyze_app.command("headways")
def analyze_headways(
    ctx: typer.Context,
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    study: StudyOpt = None,
    fmt: FormatOpt = Format.table,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
) -> None:
    """Headway and flow of every detector crossing."""
    rows = commands.check_limit(limit, show_all)
    commands.analyze(data_dir(ctx), "headways", where, run, fmt, out, limit=rows, study=study)


@analyze_app.command("metric")
def analyze_metric(
    ctx: typer.Context,
    name: Annotated[
        Metric,
        typer.Argument(
            help="A table of queries/final or queries/intermediate (the file name without .sql).",
            case_sensitive=False,
            callback=_plain,
        ),
    ],
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    var: Annotated[
        list[str] | None,
        typer.Option("--var", help="NAME=VALUE for a tunable the file reads (repeatable)."),
    ] = None,
    study: StudyOpt = None,
    fmt: FormatOpt = Format.table,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
) -> None:
    """Any metric table (penetration, travel_times, queue_lengths, platoons, ...)."""
    rows = commands.check_limit(limit, show_all)
    variables = commands.parse_sets(var, "--var")
    commands.analyze(
        data_dir(ctx), name, where, run, fmt, out, variables=variables, limit=rows, study=study
    )


@analyze_app.command("discharge")
def analyze_discharge(
    ctx: typer.Context,
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    study: StudyOpt = None,
    fmt: FormatOpt = Format.table,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
    max_headway_s: Annotated[
        float, typer.Option(help="The queue has gone at the first longer headway, s.")
    ] = 10.0,
    saturation_from: Annotated[
        int, typer.Option(help="First queue position of the saturation headway (HCM: 5).")
    ] = 5,
    lost_time_positions: Annotated[
        int, typer.Option(help="Positions summed in the start-up lost time (HCM: 4).")
    ] = 4,
    headways: Annotated[bool, typer.Option(help="Also list every crossing.")] = False,
) -> None:
    """Queue discharge: saturation headway and flow, lost time, headway by position and leader."""
    commands.analyze_topic(
        data_dir(ctx),
        "discharge",
        where,
        run,
        fmt,
        out,
        {
            "max_headway_s": max_headway_s,
            "saturation_from_position": saturation_from,
            "lost_time_positions": lost_time_positions,
            "include_headways": headways,
        },
        limit=commands.check_limit(limit, show_all),
        study=study,
    )


@analyze_app.command("fundamental")
def analyze_fundamental(
    ctx: typer.Context,
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    study: StudyOpt = None,
    fmt: FormatOpt = Format.table,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
    window_s: Annotated[float, typer.Option(help="Time window of a cell, s.")] = 10.0,
    window_m: Annotated[float, typer.Option(help="Space window of a cell, m.")] = 50.0,
) -> None:
    """Edie flow, density and speed per space-time cell, beside the equilibrium curves."""
    commands.analyze_topic(
        data_dir(ctx),
        "fundamental",
        where,
        run,
        fmt,
        out,
        {"window_s": window_s, "window_m": window_m},
        limit=commands.check_limit(limit, show_all),
        study=study,
    )


@analyze_app.command("safety")
def analyze_safety(
    ctx: typer.Context,
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    study: StudyOpt = None,
    fmt: FormatOpt = Format.table,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
    ttc_s: Annotated[float, typer.Option(help="TTC threshold, s.")] = 1.5,
    time_gap_s: Annotated[float, typer.Option(help="Time-gap threshold, s.")] = 1.0,
) -> None:
    """Time gap, TTC, deceleration and jerk per run and vehicle type; braking per model."""
    commands.analyze_topic(
        data_dir(ctx),
        "safety",
        where,
        run,
        fmt,
        out,
        {"ttc_threshold_s": ttc_s, "time_gap_threshold_s": time_gap_s},
        limit=commands.check_limit(limit, show_all),
        study=study,
    )


@app.command("compare")
def compare(
    ctx: typer.Context,
    a: Annotated[str | None, typer.Option("--a", help="Selection A: predicate on runs.")] = None,
    b: Annotated[str | None, typer.Option("--b", help="Selection B: predicate on runs.")] = None,
    run_a: Annotated[
        list[str] | None, typer.Option("--run-a", help="Selection A as run ids (repeatable).")
    ] = None,
    run_b: Annotated[
        list[str] | None, typer.Option("--run-b", help="Selection B as run ids (repeatable).")
    ] = None,
    fmt: FormatOpt = Format.table,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
) -> None:
    """Two selections of runs side by side: every metric, the difference, a Welch 95 % CI."""
    rows = commands.check_limit(limit, show_all)
    commands.compare(data_dir(ctx), a, b, run_a, run_b, fmt, out, limit=rows)


@app.command("sql")
def sql(
    ctx: typer.Context,
    query: Annotated[
        str | None, typer.Argument(help="SQL over runs, steps, events, links.")
    ] = None,
    file: Annotated[Path | None, typer.Option("--file", help="Read the query from a file.")] = None,
    where: WhereOpt = None,
    study: StudyOpt = None,
    fmt: FormatOpt = Format.table,
    out_file: Annotated[
        Path | None,
        typer.Option("--out", help="Write every row to FILE.parquet, .csv or .json (atomic)."),
    ] = None,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
    timeout_s: Annotated[
        float,
        typer.Option("--timeout", help="Stop the query after this many seconds."),
    ] = sandbox.DEFAULT_TIMEOUT_S,
    memory: Annotated[
        str, typer.Option("--memory", help="DuckDB's memory limit for the query, e.g. 500MB.")
    ] = sandbox.DEFAULT_MEMORY,
) -> None:
    """One SELECT over the catalog views (runs, steps, events, links, every metric).

    The connection reads only the store and writes nowhere: COPY, ATTACH, CREATE, file
    functions outside the store and several statements are refused; export with --out.
    A query longer than --timeout or larger than --memory is stopped with one line.
    """
    rows = commands.check_limit(limit, show_all)
    commands.sql(
        data_dir(ctx), query, file, where, fmt, out, out_file=out_file, limit=rows, study=study,
        limits=sandbox.Limits(timeout_s, memory),
    )  # fmt: skip


@app.command("runs")
def runs(
    ctx: typer.Context,
    where: WhereOpt = None,
    study: StudyOpt = None,
    stale: Annotated[
        bool, typer.Option("--stale", help="List the stale runs (computed by other code).")
    ] = False,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
    fmt: FormatOpt = Format.table,
) -> None:
    """List the runs in the store (or those --where / --study select)."""
    commands.list_runs(
        data_dir(ctx), where, commands.check_limit(limit, show_all), fmt, out, study=study,
        stale=stale,
    )  # fmt: skip


@reproduce_app.command("macro")
def reproduce_macro(ctx: typer.Context, fmt: FormatOpt = Format.table) -> None:
    """Micro vs macro: flow through the first signal in 60 s, red light, 3 models x 3 a_max."""
    commands.reproduce(data_dir(ctx), "macro", fmt, out, err)


@reproduce_app.command("arterial")
def reproduce_arterial(
    ctx: typer.Context,
    seed: Annotated[
        list[int] | None,
        typer.Option(
            "--seed",
            help="Seeds per case (repeatable; default " + " ".join(map(str, ARTERIAL_SEEDS)) + ").",
        ),
    ] = None,
    scenario_dir: Annotated[
        Path | None,
        typer.Option(
            "--scenario",
            "--scenario-dir",
            help="A SUMO scenario (.sumocfg file or directory) instead of the arterial.",
        ),
    ] = None,
    duration: Annotated[
        float | None,
        typer.Option(
            help=f"Seconds of demand per run (default {paper.ARTERIAL_DURATION_S:g}; "
            "a .sumocfg: its end)."
        ),
    ] = None,
    share: Annotated[
        list[float] | None,
        typer.Option(
            "--share",
            help="Equipped shares besides 0 % (repeatable; default "
            + " ".join(f"{x:g}" for x in paper.ARTERIAL_SHARES)
            + ").",
        ),
    ] = None,
    seeds: Annotated[
        str | None,
        typer.Option(
            "--seeds",
            metavar="FIRST-LAST",
            help="Seeds per case as a range, e.g. 1-40 (instead of repeating --seed).",
        ),
    ] = None,
    platoon_links: Annotated[
        str | None,
        typer.Option(
            "--platoon-links",
            metavar="EDGE,EDGE,...",
            help="The CACC platoon links: edge ids (comma-separated), base / extra where the "
            "scenario declares them (the generated arterial, North Bethesda, an acclab.json), "
            "or auto: the approaches of the most saturated signal of the 0 % runs. Default: "
            "base and extra where declared, else auto. Same as --set platoon_links=...",
        ),
    ] = None,
    arms: Annotated[
        str | None,
        typer.Option(
            "--arms",
            metavar="ARM,ARM,...",
            help="The study's arms among none (0 %), acc, cacc_base, cacc_extra, cacc_auto "
            "(the finder's links); default: none,acc and the scenario's CACC arms.",
        ),
    ] = None,
    sets: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="FIELD=VALUE for every run of the study, e.g. network=repaired or "
            "equipped_model=sumo_acc_cacc (a study of its own, named after the values).",
        ),
    ] = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    fmt: FormatOpt = Format.table,
) -> None:
    """Tables 6 and 7, the bottleneck test, paired intervals and verdicts: ACC/CACC x 0-75 %,
    base and extra links, 10 seeds per case."""
    params: dict[str, Any] = {"options": commands.parse_sets(sets, "--set")}
    if seed and seeds:
        raise AcclabError("give the seeds with --seed or with --seeds, not both")
    if seed:
        params["seeds"] = tuple(seed)
    if seeds:
        params["seeds"] = commands.seed_range(seeds, "--seeds")
    if share:
        params["shares"] = tuple(share)
    if duration is not None:
        params["duration_s"] = duration
    if scenario_dir is not None:
        params["scenario"] = commands.scenario_path(scenario_dir)
    if platoon_links is not None:
        params["platoon_links"] = platoon_links
    if arms is not None:
        params["arms"] = arms
    commands.reproduce(
        data_dir(ctx), "arterial", fmt, out, err, workers=workers, scheduler=scheduler, **params
    )


@reproduce_app.command("penetration")
def reproduce_penetration(
    ctx: typer.Context,
    orderings: OrderingsOpt = 100,
    seed: SeedOpt = 0,
    steps: Annotated[
        str | None, typer.Option(help="Steps log: none (default), all, every=N.")
    ] = None,
    a_max: Annotated[
        float, typer.Option("--a-max", help="Maximal acceleration of every vehicle, m/s².")
    ] = paper.DEFAULT_A_MAX_MPS2,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    fmt: FormatOpt = Format.table,
) -> None:
    """The paper's 72 ACC/CACC cases (section 4) beside the equilibrium curve f(lambda)."""
    params: dict[str, Any] = {"orderings": orderings, "seed": seed, "a_max": a_max}
    record_every = commands.parse_steps(steps)
    if record_every is not None:
        params["record_every"] = record_every
    commands.reproduce(
        data_dir(ctx), "penetration", fmt, out, err, workers=workers, scheduler=scheduler,
        **params,
    )  # fmt: skip


@reproduce_app.command("ordering")
def reproduce_ordering(
    ctx: typer.Context,
    orderings: OrderingsOpt = 100,
    seed: SeedOpt = 0,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    fmt: FormatOpt = Format.table,
) -> None:
    """Equipped vehicles at the head, the tail, interleaved or random (section 4)."""
    commands.reproduce(
        data_dir(ctx), "ordering", fmt, out, err, workers=workers, scheduler=scheduler,
        orderings=orderings, seed=seed,
    )  # fmt: skip


@app.command("sweep")
def sweep(
    ctx: typer.Context,
    simulator: Annotated[
        Simulator, typer.Argument(help="The simulator.", case_sensitive=False, callback=_plain)
    ] = Simulator.micro,
    assign: Annotated[
        list[str] | None,
        typer.Option(
            "--set", help="FIELD=V1,V2,... : a grid axis (repeatable; one value fixes it)."
        ),
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option(
            help="TOML with simulator, name, replicates, \\[base], \\[grid] (docs/sweeps.md)."
        ),
    ] = None,
    replicates: Annotated[int | None, typer.Option(help="Orderings per grid point.")] = None,
    steps: Annotated[str | None, typer.Option(help="Steps log: all, none or every=N.")] = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    name: Annotated[str | None, typer.Option(help="A name kept with the sweep.")] = None,
    fmt: FormatOpt = Format.table,
) -> None:
    """Run a grid over any config fields as one resumable sweep (local cores or Dask)."""
    commands.sweep(
        data_dir(ctx), simulator, assign or [], config, replicates, steps, workers, scheduler,
        name, fmt, out, err,
    )  # fmt: skip


@app.command("view")
def view(
    ctx: typer.Context,
    run_ids: Annotated[list[str], typer.Argument(help="One run id, or two side by side.")],
    out_file: Annotated[
        Path | None, typer.Option("--out", help="The .rrd to write (default DATA_DIR/views/).")
    ] = None,
    spawn: Annotated[bool, typer.Option(help="Open the rerun viewer if one is available.")] = False,
    align_start: Annotated[bool, typer.Option(help="Start every run's clock at 0.")] = False,
) -> None:
    """Write an offline rerun recording (.rrd) of stored runs."""
    commands.view(data_dir(ctx), run_ids, out_file, spawn, align_start, out)


@app.command("plot")
def plot(
    ctx: typer.Context,
    name: Annotated[
        Figure,
        typer.Argument(
            help="A figure (docs/figures.md) or all.", case_sensitive=False, callback=_plain
        ),
    ],
    out_dir: Annotated[Path, typer.Option("--out", help="Directory of the PNGs.")] = Path(
        "figures"
    ),
    where: WhereOpt = None,
    study: StudyMapOpt = None,
    run: RunIdsOpt = None,
    device: Annotated[
        str | None, typer.Option(help="pcd: the device (signal controller, SUMO tls id).")
    ] = None,
    phase: Annotated[int | None, typer.Option(help="pcd: the phase.")] = None,
) -> None:
    """PNG figures of the paper's plots from the stored runs; ``pcd`` draws the Purdue
    Coordination Diagram of one phase (--device, --phase) of --run ID or --study ID."""
    if name == "pcd":
        if device is None or phase is None:
            raise AcclabError("plot pcd needs --device and --phase")
        if (run is None) == (study is None) or (study is not None and len(study) != 1):
            raise AcclabError("plot pcd needs --run ID (repeatable) or one --study ID")
        target = out_dir / f"pcd-{device}-phase{phase}.png"
        out_dir.mkdir(parents=True, exist_ok=True)
        study_id = study[0].split("=", 1)[-1] if study else None
        commands.plot_pcd(data_dir(ctx), target, device, phase, run, study_id, out)
        return
    if run or device is not None or phase is not None:
        raise AcclabError("--run, --device and --phase are options of plot pcd")
    commands.plot(data_dir(ctx), name, out_dir, where, out, studies=commands.study_map(study))


@app.command("report")
def report(
    ctx: typer.Context,
    out_file: Annotated[Path, typer.Option("--out", help="The HTML file.")] = Path("report.html"),
    where: WhereOpt = None,
    study: StudyMapOpt = None,
    figures: Annotated[
        bool,
        typer.Option(
            "--figures/--no-figures",
            help="Draw the figures; --no-figures writes the tables only (seconds sooner) "
            "and says so where the figures would be.",
        ),
    ] = True,
) -> None:
    """One self-contained HTML report: the paper's tables and figures beside ours."""
    commands.report(
        data_dir(ctx), out_file, where, out, studies=commands.study_map(study), figures=figures
    )


@import_app.command("hires")
def import_hires(
    ctx: typer.Context,
    events: Annotated[
        Path,
        typer.Argument(
            help="Controller log: Parquet or CSV with TimeStamp, DeviceId, "
            "EventId, Parameter (Indiana event codes)."
        ),
    ],
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            help="Detector configuration: DeviceId, Phase, Parameter, "
            "Function (Presence, Advance, Yellow_Red, stop bar count).",
        ),
    ] = None,
) -> None:
    """Import a high-resolution controller event log as batches of simulator hires (one per
    device; docs/atspm.md)."""
    commands.import_log(data_dir(ctx), events, config, out, err)


# ---------------------------------------------------------------- the store


@app.command("studies")
def studies_cmd(ctx: typer.Context, fmt: FormatOpt = Format.table) -> None:
    """The studies in the store: batches, runs, status, the command that reproduces each."""
    commands.list_studies(data_dir(ctx), fmt, out)


@app.command("verify")
def verify(ctx: typer.Context) -> None:
    """Check every batch against the SHA-256 of its manifest; quarantine those that fail."""
    commands.verify(data_dir(ctx), out)


@app.command("check")
def check(
    ctx: typer.Context,
    study: Annotated[
        str | None,
        typer.Option("--study", help="Only the batches of this study (`acclab studies`)."),
    ] = None,
) -> None:
    """Run the data tests of queries/tests (keys, accepted values, references) on the store.

    Prints each test and the first rows that break it. Exit 0 when every test passes, 1
    when one fails, 2 on bad input (no store, an unknown or incomplete study).
    """
    from pipeline.commands.check import check as run_checks

    if run_checks(data_dir(ctx), study, out):
        raise typer.Exit(1)


@app.command("prune")
def prune(
    ctx: typer.Context,
    stale: Annotated[
        bool, typer.Option("--stale", help="Remove the batches computed by other code.")
    ] = False,
) -> None:
    """Remove batches from the store (today: the stale ones)."""
    commands.prune(data_dir(ctx), stale, out)


def _started() -> None:
    """Python's own SIGINT handling again (KeyboardInterrupt, the guard), once inside the
    guard: until then (loading, typer building the command tree, parsing the root options)
    Ctrl-C is the starting handler's one line and exit 130."""
    if _STARTING and signal.getsignal(signal.SIGINT) is _interrupted_while_starting:
        signal.signal(signal.SIGINT, _PREVIOUS_SIGINT)


_started()  # imported as a library (a notebook, the tests): nothing more to wait for


def main() -> None:
    if _STARTING:  # the command line: the starting handler until the guard takes over
        signal.signal(signal.SIGINT, _interrupted_while_starting)
    sys.exit(app())


if __name__ == "__main__":
    main()
