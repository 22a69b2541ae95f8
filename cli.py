"""acclab command line: thin wrappers that parse flags, call one pipeline function, print.

Every user error (bad value, unknown model, malformed SQL, missing run) is one line on
stderr and exit code 2, with nothing written.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console

from pipeline import commands
from pipeline.errors import AcclabError, one_line
from pipeline.run.engines import MicroConfig
from pipeline.run.sweep import SweepInterrupted

F = TypeVar("F", bound=Callable[..., Any])

app = typer.Typer(
    name="acclab",
    help="How much do ACC, CACC and platooning raise the throughput of signalized "
    "intersections? Run experiments, then query what happened with SQL.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
run_app = typer.Typer(help="Run one simulation batch and store it.", no_args_is_help=True)
reproduce_app = typer.Typer(help="Reproduce the paper's tables.", no_args_is_help=True)
analyze_app = typer.Typer(
    help="Metric tables over stored runs (SQL in queries/final).", no_args_is_help=True
)
app.add_typer(run_app, name="run")
app.add_typer(reproduce_app, name="reproduce")
app.add_typer(analyze_app, name="analyze")

out = Console(soft_wrap=False, width=200)
err = Console(stderr=True)


_MICRO = MicroConfig()


def micro_default(field: str) -> str:
    """The MicroConfig default of ``field`` as --help shows it."""
    value = getattr(_MICRO, field)
    if isinstance(value, tuple):
        return " ".join(f"{v:g}" for v in value)
    return "none" if value is None else str(value)


def _class_default(kind: str, field: str) -> str:
    return f"{getattr(getattr(_MICRO, kind), field):g}"


def choice(values: tuple[str, ...], help: str, **kwargs: Any) -> Any:
    """An option whose value is one of ``values``, in any case (``IDM``, ``idm``, ``Idm``).

    The value is matched case-insensitively and passed on in its canonical spelling; an
    unknown value is passed on as typed, so that the config refuses it in one line naming
    the field (a click usage error would print several lines). --help lists the values.
    """

    def canonical(value: str | None) -> str | None:
        if value is None:
            return None
        for v in values:
            if v.lower() == value.strip().lower():
                return v
        return value

    return typer.Option(
        help=help, metavar="[" + "|".join(values) + "]", callback=canonical, **kwargs
    )


@dataclass
class State:
    data_dir: Path = Path("data")


def guarded(fn: F) -> F:
    """Turn AcclabError (and stray validation errors) into one stderr line and exit 2; a
    sweep stopped by a signal into its one line and exit 128 + signal (130 SIGINT, 143
    SIGTERM)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except SweepInterrupted as exc:  # SIGINT/SIGTERM during a sweep: 130 / 143
            typer.echo(str(exc), err=True)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            typer.echo("interrupted (SIGINT)", err=True)
            raise typer.Exit(130) from None
        except AcclabError as exc:
            typer.echo(f"error: {' '.join(str(exc).split())}", err=True)
            raise typer.Exit(2) from None
        except ValueError as exc:
            typer.echo(f"error: {one_line(exc)}", err=True)
            raise typer.Exit(2) from None

    return wrapper  # type: ignore[return-value]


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
    str,
    typer.Option(
        "--format",
        "-f",
        help="table, csv or json (csv and json print every row).",
        metavar="[table|csv|json]",
        callback=lambda v: v.lower() if isinstance(v, str) else v,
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
    int | None, typer.Option(help="Local worker processes (default: all cores).")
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


@app.callback()
def main_options(ctx: typer.Context, data_dir_opt: DataDirOpt = Path("data")) -> None:
    """acclab: ACC/CACC throughput lab."""
    ctx.obj = State(data_dir=data_dir_opt)


# ---------------------------------------------------------------- run


@run_app.command("micro")
@guarded
def run_micro(
    ctx: typer.Context,
    model: Annotated[
        str | None,
        choice(("gipps", "iidm", "helly"), "Base model.", show_default=micro_default("model")),
    ] = None,
    experiment: Annotated[
        str | None,
        choice(("free_road", "red_light"), "Experiment.", show_default=micro_default("experiment")),
    ] = None,
    a_max: Annotated[
        float | None,
        typer.Option(help="Maximal acceleration, m/s^2.", show_default=micro_default("a_max_mps2")),
    ] = None,
    b: Annotated[
        float | None,
        typer.Option(help="Desired deceleration, m/s^2.", show_default=micro_default("b_mps2")),
    ] = None,
    v_max: Annotated[
        float | None,
        typer.Option(help="Maximal speed, m/s.", show_default=micro_default("v_max_mps")),
    ] = None,
    length: Annotated[
        float | None,
        typer.Option(help="Vehicle length, m.", show_default=micro_default("length_m")),
    ] = None,
    dt: Annotated[
        float | None, typer.Option(help="Time step, s.", show_default=micro_default("dt_s"))
    ] = None,
    delta1: Annotated[
        float | None, typer.Option(help="IIDM gap exponent.", show_default=micro_default("delta1"))
    ] = None,
    delta2: Annotated[
        float | None,
        typer.Option(help="IIDM free-acceleration exponent.", show_default=micro_default("delta2")),
    ] = None,
    alpha1: Annotated[
        float | None,
        typer.Option(help="Helly speed gain, 1/s.", show_default=micro_default("alpha1_per_s")),
    ] = None,
    alpha2: Annotated[
        float | None,
        typer.Option(help="Helly gap gain, 1/s^2.", show_default=micro_default("alpha2_per_s2")),
    ] = None,
    tau_ordinary: Annotated[
        float | None,
        typer.Option(help="Ordinary tau, s.", show_default=_class_default("ordinary", "tau_s")),
    ] = None,
    g_min_ordinary: Annotated[
        float | None,
        typer.Option(help="Ordinary g_min, m.", show_default=_class_default("ordinary", "g_min_m")),
    ] = None,
    tau_acc: Annotated[
        float | None, typer.Option(help="ACC tau, s.", show_default=_class_default("acc", "tau_s"))
    ] = None,
    g_min_acc: Annotated[
        float | None,
        typer.Option(help="ACC g_min, m.", show_default=_class_default("acc", "g_min_m")),
    ] = None,
    tau_cacc: Annotated[
        float | None,
        typer.Option(help="CACC tau, s.", show_default=_class_default("cacc", "tau_s")),
    ] = None,
    g_min_cacc: Annotated[
        float | None,
        typer.Option(help="CACC g_min, m.", show_default=_class_default("cacc", "g_min_m")),
    ] = None,
    vehicles: Annotated[
        int | None,
        typer.Option(help="Vehicles in the queue.", show_default=micro_default("n_vehicles")),
    ] = None,
    duration: Annotated[
        float | None,
        typer.Option(help="Simulated seconds of green.", show_default=micro_default("duration_s")),
    ] = None,
    signal_distance: Annotated[
        float | None,
        typer.Option(
            help="red_light: distance to the second signal, m.",
            show_default=micro_default("signal_distance_m"),
        ),
    ] = None,
    detector: Annotated[
        list[float] | None,
        typer.Option(
            help="Detector position, m (repeatable).", show_default=micro_default("detectors_m")
        ),
    ] = None,
    window_start: Annotated[
        float | None,
        typer.Option(
            help="Counting window start, s.", show_default=micro_default("count_window_start_s")
        ),
    ] = None,
    window: Annotated[
        float | None,
        typer.Option(
            help="Counting window length, s.", show_default=micro_default("count_window_s")
        ),
    ] = None,
    initial_speed: Annotated[
        float | None,
        typer.Option(
            help="Initial speed, m/s (equilibrium gaps).",
            show_default=micro_default("initial_speed_mps"),
        ),
    ] = None,
    kind: Annotated[
        str | None, choice(("acc", "cacc"), "Equipped kind.", show_default=micro_default("kind"))
    ] = None,
    share: Annotated[
        float | None,
        typer.Option(help="Share of equipped vehicles, 0-1.", show_default=micro_default("share")),
    ] = None,
    placement: Annotated[
        str | None,
        choice(
            ("pattern", "random", "shuffle", "head", "tail", "interleave"),
            "Placement of the equipped vehicles (a --pattern implies pattern).",
            show_default=micro_default("placement"),
        ),
    ] = None,
    pattern: Annotated[
        str | None,
        typer.Option(
            help="Explicit queue, head first, of O/A/C (tiled to --vehicles; never longer)."
        ),
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option(help="Seed of random orderings.", show_default=micro_default("seed")),
    ] = None,
    replicates: Annotated[
        int | None,
        typer.Option(help="Orderings in the batch.", show_default=micro_default("replicates")),
    ] = None,
    iidm_free_exponent: Annotated[
        str | None,
        choice(
            ("delta1", "delta2"),
            "delta1 (as printed) or delta2 (authors' later code).",
            show_default=micro_default("iidm_free_exponent"),
        ),
    ] = None,
    head_leader_gap: Annotated[
        float | None,
        typer.Option(
            help="Free road: virtual leader this far ahead, m.",
            show_default=micro_default("head_leader_gap_m"),
        ),
    ] = None,
    creep: Annotated[
        bool | None,
        typer.Option(
            "--creep/--no-creep", help="Allow standing-behind-standing.", show_default="no-creep"
        ),
    ] = None,
    cah: Annotated[
        bool | None, typer.Option("--cah/--no-cah", help="CACC CAH blend.", show_default="cah")
    ] = None,
    cacc_coolness: Annotated[
        float | None,
        typer.Option(help="CACC coolness c, 0-1.", show_default=micro_default("cacc_coolness")),
    ] = None,
    steps: Annotated[
        str | None, typer.Option(help="Steps log: all, none or every=N.", show_default="all")
    ] = None,
    config: Annotated[Path | None, typer.Option(help="TOML file of config values.")] = None,
    fmt: FormatOpt = "table",
) -> None:
    """Run the car-following experiment (paper sections 2 and 4) and store it."""
    flags = {
        "model": model,
        "experiment": experiment,
        "a_max_mps2": a_max,
        "b_mps2": b,
        "v_max_mps": v_max,
        "length_m": length,
        "dt_s": dt,
        "delta1": delta1,
        "delta2": delta2,
        "alpha1_per_s": alpha1,
        "alpha2_per_s2": alpha2,
        "n_vehicles": vehicles,
        "duration_s": duration,
        "signal_distance_m": signal_distance,
        "detectors_m": tuple(detector) if detector else None,
        "count_window_start_s": window_start,
        "count_window_s": window,
        "initial_speed_mps": initial_speed,
        "kind": kind,
        "share": share,
        "placement": placement,
        "pattern": pattern,
        "seed": seed,
        "replicates": replicates,
        "iidm_free_exponent": iidm_free_exponent,
        "head_leader_gap_m": head_leader_gap,
        "no_creep": None if creep is None else not creep,
        "cah_enabled": cah,
        "cacc_coolness": cacc_coolness,
    }
    classes = {
        "ordinary": (tau_ordinary, g_min_ordinary),
        "acc": (tau_acc, g_min_acc),
        "cacc": (tau_cacc, g_min_cacc),
    }
    summary = commands.run_micro(data_dir(ctx), flags, classes, steps, config)
    commands.show_run_summary(summary, fmt, out)


SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="FIELD=VALUE for any config field (repeatable)."),
]


@run_app.command("macro")
@guarded
def run_macro(
    ctx: typer.Context,
    model: Annotated[str | None, choice(("gipps", "iidm", "helly"), "Base model.")] = None,
    experiment: Annotated[str | None, choice(("free_road", "red_light"), "Experiment.")] = None,
    a_max: Annotated[float | None, typer.Option(help="Maximal acceleration, m/s^2.")] = None,
    duration: Annotated[float | None, typer.Option(help="Simulated seconds.")] = None,
    flux: Annotated[
        str | None,
        choice(("supply_limited", "paper"), "supply_limited (default) or paper (f = rho V)."),
    ] = None,
    gap_mode: Annotated[
        str | None,
        choice(("mean_next", "own"), "mean_next (default, authors' code) or own (printed)."),
    ] = None,
    convection: Annotated[
        str | None,
        choice(
            ("upwind", "downwind", "none"), "upwind (printed), downwind (authors' code) or none."
        ),
    ] = None,
    paper_literal: Annotated[
        bool, typer.Option(help="The equations exactly as printed (every choice).")
    ] = False,
    sets: SetOpt = None,
    steps: Annotated[str | None, typer.Option(help="Links log: all, none or every=N.")] = None,
    config: Annotated[Path | None, typer.Option(help="TOML file of config values.")] = None,
    fmt: FormatOpt = "table",
) -> None:
    """Run the macroscopic model (paper section 3) and store it (docs/macro.md)."""
    flags = {
        "model": model,
        "experiment": experiment,
        "a_max_mps2": a_max,
        "duration_s": duration,
        "flux": flux,
        "gap_mode": gap_mode,
        "convection": convection,
    }
    summary = commands.run_macro(data_dir(ctx), flags, sets, paper_literal, steps, config)
    commands.show_run_summary(summary, fmt, out)


@run_app.command("sumo")
@guarded
def run_sumo(
    ctx: typer.Context,
    scenario_dir: Annotated[
        Path | None,
        typer.Option(
            "--scenario",
            "--scenario-dir",
            help="A SUMO scenario: a .sumocfg file, or a directory with net, flows and turns "
            "files; default: the generated arterial.",
        ),
    ] = None,
    share: Annotated[float | None, typer.Option(help="Share of equipped vehicles, 0-1.")] = None,
    kind: Annotated[str | None, choice(("acc", "cacc"), "Equipped kind.")] = None,
    platoon_links: Annotated[
        str | None, typer.Option(help="base, extra, none, or a comma-separated edge list.")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Demand and equipped-vehicle seed.")] = None,
    duration: Annotated[float | None, typer.Option(help="Seconds of demand.")] = None,
    step_length: Annotated[float | None, typer.Option(help="SUMO step, s.")] = None,
    record_every: Annotated[
        float | None, typer.Option(help="Seconds between step rows (0: no steps log).")
    ] = None,
    model: Annotated[
        str | None, choice(("IDM", "EIDM"), "SUMO car-following model.", show_default="IDM")
    ] = None,
    sets: SetOpt = None,
    config: Annotated[Path | None, typer.Option(help="TOML file of config values.")] = None,
    fmt: FormatOpt = "table",
) -> None:
    """Run the SUMO arterial (or --scenario-dir) with the platoon manager and store it."""
    flags = {
        "scenario_dir": scenario_dir,
        "share": share,
        "kind": kind,
        "platoon_links": platoon_links,
        "seed": seed,
        "duration_s": duration,
        "step_length_s": step_length,
        "record_every_s": record_every,
        "car_follow_model": model,
    }
    summary = commands.run_sumo(data_dir(ctx), flags, sets, config)
    commands.show_run_summary(summary, fmt, out)


# ---------------------------------------------------------------- reproduce


@reproduce_app.command("throughput")
@guarded
def reproduce_throughput(ctx: typer.Context, fmt: FormatOpt = "table") -> None:
    """The paper's Table 3: 3 models x 2 experiments x a_max 0.8, 1.5, 2.5."""
    commands.reproduce_throughput(data_dir(ctx), fmt, out, err)


# ---------------------------------------------------------------- analyze / sql / runs


@analyze_app.command("throughput")
@guarded
def analyze_throughput(
    ctx: typer.Context,
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    fmt: FormatOpt = "table",
    limit: LimitOpt = None,
    show_all: AllOpt = False,
) -> None:
    """Vehicles through each detector within the counting window, per run."""
    rows = commands.check_limit(limit, show_all)
    commands.analyze(data_dir(ctx), "throughput", where, run, fmt, out, limit=rows)


@analyze_app.command("headways")
@guarded
def analyze_headways(
    ctx: typer.Context,
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    fmt: FormatOpt = "table",
    limit: LimitOpt = None,
    show_all: AllOpt = False,
) -> None:
    """Headway and flow of every detector crossing."""
    rows = commands.check_limit(limit, show_all)
    commands.analyze(data_dir(ctx), "headways", where, run, fmt, out, limit=rows)


@analyze_app.command("metric")
@guarded
def analyze_metric(
    ctx: typer.Context,
    name: Annotated[str, typer.Argument(help="A file of queries/final or intermediate, no .sql.")],
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    var: Annotated[
        list[str] | None,
        typer.Option("--var", help="NAME=VALUE for a tunable the file reads (repeatable)."),
    ] = None,
    study: StudyOpt = None,
    fmt: FormatOpt = "table",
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
@guarded
def analyze_discharge(
    ctx: typer.Context,
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    fmt: FormatOpt = "table",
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
    )


@analyze_app.command("fundamental")
@guarded
def analyze_fundamental(
    ctx: typer.Context,
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    fmt: FormatOpt = "table",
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
    )


@analyze_app.command("safety")
@guarded
def analyze_safety(
    ctx: typer.Context,
    where: WhereOpt = None,
    run: RunIdsOpt = None,
    fmt: FormatOpt = "table",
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
    )


@app.command("compare")
@guarded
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
    fmt: FormatOpt = "table",
    limit: LimitOpt = None,
    show_all: AllOpt = False,
) -> None:
    """Two selections of runs side by side: every metric, the difference, a Welch 95 % CI."""
    rows = commands.check_limit(limit, show_all)
    commands.compare(data_dir(ctx), a, b, run_a, run_b, fmt, out, limit=rows)


@app.command("sql")
@guarded
def sql(
    ctx: typer.Context,
    query: Annotated[
        str | None, typer.Argument(help="SQL over runs, steps, events, links.")
    ] = None,
    file: Annotated[Path | None, typer.Option("--file", help="Read the query from a file.")] = None,
    where: WhereOpt = None,
    study: StudyOpt = None,
    fmt: FormatOpt = "table",
    out_file: Annotated[
        Path | None,
        typer.Option("--out", help="Write every row to FILE.parquet, .csv or .json (atomic)."),
    ] = None,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
) -> None:
    """One SELECT over the catalog views (runs, steps, events, links, every metric).

    The connection reads only the store and writes nowhere: COPY, ATTACH, CREATE, file
    functions outside the store and several statements are refused; export with --out.
    """
    rows = commands.check_limit(limit, show_all)
    commands.sql(
        data_dir(ctx), query, file, where, fmt, out, out_file=out_file, limit=rows, study=study
    )


@app.command("runs")
@guarded
def runs(
    ctx: typer.Context,
    where: WhereOpt = None,
    study: StudyOpt = None,
    stale: Annotated[
        bool, typer.Option("--stale", help="List the stale runs (computed by other code).")
    ] = False,
    limit: LimitOpt = None,
    show_all: AllOpt = False,
    fmt: FormatOpt = "table",
) -> None:
    """List the runs in the store (or those --where / --study select)."""
    commands.list_runs(
        data_dir(ctx), where, commands.check_limit(limit, show_all), fmt, out, study=study,
        stale=stale,
    )  # fmt: skip


@reproduce_app.command("macro")
@guarded
def reproduce_macro(ctx: typer.Context, fmt: FormatOpt = "table") -> None:
    """Micro vs macro: flow through the first signal in 60 s, red light, 3 models x 3 a_max."""
    commands.reproduce_macro(data_dir(ctx), fmt, out, err)


@reproduce_app.command("arterial")
@guarded
def reproduce_arterial(
    ctx: typer.Context,
    seed: Annotated[
        list[int] | None,
        typer.Option("--seed", help="Seeds per case (repeatable; default 1 to 10)."),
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
        typer.Option(help="Seconds of demand per run (default 3600; a .sumocfg: its end)."),
    ] = None,
    share: Annotated[
        list[float] | None,
        typer.Option(
            "--share", help="Equipped shares besides 0 % (repeatable; default 0.25 0.5 0.75)."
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
    fmt: FormatOpt = "table",
) -> None:
    """Tables 6 and 7, the bottleneck test, paired intervals and verdicts: ACC/CACC x 0-75 %,
    base and extra links, 10 seeds per case."""
    commands.reproduce_arterial(
        data_dir(ctx), seed or list(range(1, 11)), scenario_dir, duration, workers, scheduler,
        fmt, out, err, options=commands.parse_sets(sets, "--set"), shares=share,
    )  # fmt: skip


@reproduce_app.command("penetration")
@guarded
def reproduce_penetration(
    ctx: typer.Context,
    orderings: OrderingsOpt = 100,
    seed: SeedOpt = 0,
    steps: Annotated[
        str | None, typer.Option(help="Steps log: none (default), all, every=N.")
    ] = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    fmt: FormatOpt = "table",
) -> None:
    """The paper's 72 ACC/CACC cases (section 4) beside the equilibrium curve f(lambda)."""
    commands.reproduce_penetration(
        data_dir(ctx), orderings, seed, steps, workers, scheduler, fmt, out, err
    )


@reproduce_app.command("ordering")
@guarded
def reproduce_ordering(
    ctx: typer.Context,
    orderings: OrderingsOpt = 100,
    seed: SeedOpt = 0,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    fmt: FormatOpt = "table",
) -> None:
    """Equipped vehicles at the head, the tail, interleaved or random (section 4)."""
    commands.reproduce_ordering(data_dir(ctx), orderings, seed, workers, scheduler, fmt, out, err)


@app.command("sweep")
@guarded
def sweep(
    ctx: typer.Context,
    simulator: Annotated[
        str,
        typer.Argument(
            help="micro, macro or sumo (any case).",
            callback=lambda v: v.lower() if isinstance(v, str) else v,
        ),
    ] = "micro",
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
    fmt: FormatOpt = "table",
) -> None:
    """Run a grid over any config fields as one resumable sweep (local cores or Dask)."""
    commands.sweep(
        data_dir(ctx), simulator, assign or [], config, replicates, steps, workers, scheduler,
        name, fmt, out, err,
    )  # fmt: skip


@app.command("view")
@guarded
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
@guarded
def plot(
    ctx: typer.Context,
    name: Annotated[str, typer.Argument(help="A figure name (docs/figures.md) or 'all'.")],
    out_dir: Annotated[Path, typer.Option("--out", help="Directory of the PNGs.")] = Path(
        "figures"
    ),
    where: WhereOpt = None,
    study: Annotated[
        list[str] | None,
        typer.Option(
            "--study",
            help="NAME=ID: read study ID in place of NAME (e.g. arterial=arterial-north_bethesda"
            "-repaired); repeatable.",
        ),
    ] = None,
) -> None:
    """PNG figures of the paper's plots from the stored runs."""
    commands.plot(data_dir(ctx), name, out_dir, where, out, studies=commands.study_map(study))


@app.command("report")
@guarded
def report(
    ctx: typer.Context,
    out_file: Annotated[Path, typer.Option("--out", help="The HTML file.")] = Path("report.html"),
    where: WhereOpt = None,
    study: Annotated[
        list[str] | None,
        typer.Option(
            "--study",
            help="NAME=ID: read study ID in place of NAME (e.g. arterial=arterial-north_bethesda"
            "-repaired); repeatable.",
        ),
    ] = None,
) -> None:
    """One self-contained HTML report: the paper's tables and figures beside ours."""
    commands.report(data_dir(ctx), out_file, where, out, studies=commands.study_map(study))


# ---------------------------------------------------------------- the store


@app.command("studies")
@guarded
def studies_cmd(ctx: typer.Context, fmt: FormatOpt = "table") -> None:
    """The studies in the store: batches, runs, status, the command that reproduces each."""
    commands.list_studies(data_dir(ctx), fmt, out)


@app.command("verify")
@guarded
def verify(ctx: typer.Context) -> None:
    """Check every batch against the SHA-256 of its manifest; quarantine those that fail."""
    commands.verify(data_dir(ctx), out)


@app.command("prune")
@guarded
def prune(
    ctx: typer.Context,
    stale: Annotated[
        bool, typer.Option("--stale", help="Remove the batches computed by other code.")
    ] = False,
) -> None:
    """Remove batches from the store (today: the stale ones)."""
    commands.prune(data_dir(ctx), stale, out)


def main() -> None:
    sys.exit(app())


if __name__ == "__main__":
    main()
