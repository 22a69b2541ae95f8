"""Reproductions of the paper's tables: run what is missing, then read the metric SQL.

Each reproduction is a *study* (``pipeline.store.studies``): it runs (or finds) its batches,
records exactly which batches it consists of, and reads its tables through a catalog
restricted to that study, so no run of another experiment can enter its numbers.

``reproduce_throughput`` is the paper's Table 3: Gipps, IIDM, Helly x free road, red light
x a_max 0.8, 1.5, 2.5, vehicles through the first signal in the first 60 s of green. The
runs simulate 65 s so that the first vehicle *not* counted is visible too: several cells
sit within half a second of the cut-off (pipeline/errata.md).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import pyarrow as pa

from pipeline.analysis import paper
from pipeline.analysis.paper import A_MAX_VALUES, EXPERIMENTS, MODELS
from pipeline.analysis.tables import (
    arterial_tables,
    macro_table,
    ordering_table,
    penetration_table,
    table3,
)
from pipeline.errors import AcclabError
from pipeline.run.assignments import format_set
from pipeline.run.runner import build_config, run_batch
from pipeline.run.sweep import Progress as SweepProgress
from pipeline.run.sweep import SweepSpec, run_sweep
from pipeline.sql.catalog import open_catalog
from pipeline.sql.loader import run_metric
from pipeline.store import studies

Progress = Callable[[str], None]


def table3_configs(duration_s: float = 65.0) -> list[dict]:
    return [
        {
            "model": model,
            "experiment": experiment,
            "a_max_mps2": a_max,
            "duration_s": duration_s,
            "record_every": 1,
        }
        for a_max in A_MAX_VALUES
        for experiment in EXPERIMENTS
        for model in MODELS
    ]


STUDY_COMMANDS = studies.STUDY_COMMANDS


def record_study(
    data_dir: Path,
    name: str,
    params: dict,
    defaults: dict,
    command: str,
    roles: dict[str, str],
) -> str:
    """Write the study record (exactly these batches) and return its id."""
    study_id = studies.study_id_for(name, params, defaults)
    studies.save(data_dir, study_id, name, params, roles, command)
    return study_id


def reproduce_throughput(data_dir: Path, progress: Progress | None = None) -> pa.Table:
    """Run (or reuse) the 18 cases and return our Table 3 beside the paper's (study
    ``table3``)."""
    roles: dict[str, str] = {}
    for overrides in table3_configs():
        config = build_config("micro", overrides)
        info = run_batch(data_dir, "micro", config)
        roles[info.batch_id] = (
            f"{overrides['model']}/{overrides['experiment']}/{overrides['a_max_mps2']}"
        )
        if progress:
            progress(
                f"{overrides['model']} {overrides['experiment']} a_max {overrides['a_max_mps2']}"
            )
    study_id = record_study(data_dir, "table3", {}, {}, STUDY_COMMANDS["table3"], roles)
    return table3(open_catalog(data_dir, study=study_id))


# ---------------------------------------------------------------- penetration (section 4)

SHARES = paper.PENETRATION_SHARES
KINDS = paper.EQUIPPED_KINDS


def penetration_specs(
    orderings: int = paper.ORDERINGS_PER_CASE,
    seed: int = 0,
    record_every: int = 0,
    a_max: float = paper.DEFAULT_A_MAX_MPS2,
) -> list[SweepSpec]:
    """The paper's 72 cases (random orderings below 100 %, one run at 100 %) + 0 % baseline."""
    base = {"record_every": record_every, "seed": seed, "a_max_mps2": a_max}
    common = {"model": list(MODELS), "experiment": list(EXPERIMENTS)}
    return [
        SweepSpec(
            name="penetration",
            base={**base, "placement": "random"},
            grid={**common, "kind": list(KINDS), "share": list(SHARES)},
            replicates=orderings,
        ),
        SweepSpec(
            name="penetration-100",
            base={**base, "placement": "random", "share": 1.0},
            grid={**common, "kind": list(KINDS)},
            replicates=1,
        ),
        SweepSpec(name="penetration-0", base={**base, "share": 0.0}, grid=common, replicates=1),
    ]


def run_specs(
    data_dir: Path,
    specs: list[SweepSpec],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: SweepProgress | None = None,
) -> dict[str, str]:
    """Run several sweeps as one job (the progress callback sees one running total); return
    {batch_id: role} in sweep order, the role naming the sweep and the grid point."""
    for spec in specs:
        spec.configs()  # every grid point validated before anything runs or is written
    total = sum(len(s.points()) * (s.replicates or 1) for s in specs)
    offset = 0
    roles: dict[str, str] = {}
    for spec in specs:

        def shifted(done: int, _total: int, label: str, offset: int = offset) -> None:
            if progress:
                progress(offset + done, total, label)

        result = run_sweep(data_dir, spec, workers=workers, scheduler=scheduler, progress=shifted)
        for point, batch_id in zip(spec.points(), result.batch_ids, strict=True):
            grid = ",".join(f"{k}={point[k]}" for k in spec.grid)
            roles[batch_id] = f"{spec.name}:{grid}" if grid else str(spec.name)
        offset += len(result.run_ids)
    return roles


PENETRATION_DEFAULTS = {
    "orderings": paper.ORDERINGS_PER_CASE,
    "seed": 0,
    "record_every": 0,
    "a_max": paper.DEFAULT_A_MAX_MPS2,
}


def reproduce_penetration(
    data_dir: Path,
    *,
    orderings: int = paper.ORDERINGS_PER_CASE,
    seed: int = 0,
    record_every: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: SweepProgress | None = None,
) -> pa.Table:
    """Median and quartiles per case beside the equilibrium curve f(lambda) (study
    ``penetration``, or ``penetration-<digest>`` with other parameters)."""
    params = {
        "orderings": orderings,
        "seed": seed,
        "record_every": record_every,
        "a_max": paper.DEFAULT_A_MAX_MPS2,
    }
    specs = penetration_specs(orderings, seed, record_every)
    roles = run_specs(data_dir, specs, workers=workers, scheduler=scheduler, progress=progress)
    command = _command("penetration", params, PENETRATION_DEFAULTS)
    study_id = record_study(data_dir, "penetration", params, PENETRATION_DEFAULTS, command, roles)
    return penetration_table(open_catalog(data_dir, study=study_id))


def _command(name: str, params: dict, defaults: dict) -> str:
    """The CLI command that reproduces a study with these parameters."""
    flags = {"orderings": "--orderings", "seed": "--seed"}
    parts = [STUDY_COMMANDS[name]]
    for key, value in params.items():
        if key in flags and defaults.get(key) != value:
            parts.append(f"{flags[key]} {value}")
    if params.get("record_every") not in (None, 0, defaults.get("record_every")):
        parts.append(f"--steps every={params['record_every']}")
    return " ".join(parts)


# ---------------------------------------------------------------- ordering (section 4)

ORDERING_SHARES = paper.ORDERING_SHARES
PLACEMENTS = ("head", "tail", "interleave", "random")


def ordering_specs(orderings: int = paper.ORDERINGS_PER_CASE, seed: int = 0) -> list[SweepSpec]:
    base = {"record_every": 0, "seed": seed}
    common = {
        "model": list(MODELS),
        "experiment": list(EXPERIMENTS),
        "kind": list(KINDS),
        "share": list(ORDERING_SHARES),
    }
    return [
        SweepSpec(
            name="ordering",
            base=base,
            grid={**common, "placement": ["head", "tail", "interleave"]},
            replicates=1,
        ),
        SweepSpec(
            name="ordering-random",
            base={**base, "placement": "random"},
            grid=common,
            replicates=orderings,
        ),
        SweepSpec(name="penetration-0", base={**base, "share": 0.0,
                  "a_max_mps2": paper.DEFAULT_A_MAX_MPS2},
                  grid={"model": list(MODELS), "experiment": list(EXPERIMENTS)}, replicates=1),
    ]  # fmt: skip


ORDERING_DEFAULTS = {"orderings": paper.ORDERINGS_PER_CASE, "seed": 0}


def reproduce_ordering(
    data_dir: Path,
    *,
    orderings: int = paper.ORDERINGS_PER_CASE,
    seed: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: SweepProgress | None = None,
) -> pa.Table:
    """Vehicles through the first signal by placement of the equipped vehicles (study
    ``ordering``)."""
    params = {"orderings": orderings, "seed": seed}
    specs = ordering_specs(orderings, seed)
    roles = run_specs(data_dir, specs, workers=workers, scheduler=scheduler, progress=progress)
    command = _command("ordering", params, ORDERING_DEFAULTS)
    study_id = record_study(data_dir, "ordering", params, ORDERING_DEFAULTS, command, roles)
    return ordering_table(open_catalog(data_dir, study=study_id))


# ---------------------------------------------------------------- macro vs micro (section 3)


def macro_configs() -> list[tuple[str, dict]]:
    """(variant, overrides) of every macro run of the comparison."""
    from pipeline.run.engines import paper_literal

    PAPER_LITERAL = paper_literal()
    out = []
    for a_max in A_MAX_VALUES:
        for model in MODELS:
            base = {"model": model, "a_max_mps2": a_max, "experiment": "red_light"}
            out.append(("default", {**base, "record_every": 20}))
            out.append(("paper_literal", {**base, **PAPER_LITERAL, "record_every": 20}))
    return out


def reproduce_macro(data_dir: Path, progress: Progress | None = None) -> pa.Table:
    """Flow through the first signal in 60 s: macro (default and as printed) beside micro
    (study ``macro``: the 18 macro runs and the 9 red-light micro runs of Table 3)."""
    roles: dict[str, str] = {}
    for variant, overrides in macro_configs():
        info = run_batch(data_dir, "macro", build_config("macro", overrides))
        roles[info.batch_id] = f"{variant}/{overrides['model']}/{overrides['a_max_mps2']}"
        if progress:
            progress(f"macro {variant} {overrides['model']} a_max {overrides['a_max_mps2']}")
    for overrides in table3_configs():
        if overrides["experiment"] == "red_light":
            info = run_batch(data_dir, "micro", build_config("micro", overrides))
            roles[info.batch_id] = f"micro/{overrides['model']}/{overrides['a_max_mps2']}"
    study_id = record_study(data_dir, "macro", {}, {}, STUDY_COMMANDS["macro"], roles)
    return macro_table(open_catalog(data_dir, study=study_id), study_id)


# ---------------------------------------------------------------- SUMO arterial (sections 5-6)

ARTERIAL_SHARES = paper.ARTERIAL_SHARES
ARTERIAL_SEEDS = tuple(range(1, 11))  # 10 seeds: 3 cannot resolve the paper's differences


def arterial_specs(
    seeds: tuple[int, ...] = ARTERIAL_SEEDS,
    *,
    scenario: str = "arterial",
    duration_s: float | None = 3600.0,
    record_every_s: float = 0.0,
    cacc_links: tuple[str | tuple[str, ...], ...] = ("base", "extra"),
    extra: dict | None = None,
    shares: tuple[float, ...] = ARTERIAL_SHARES,
) -> list[SweepSpec]:
    """0 %, ACC and CACC x 25/50/75 %, CACC with each of ``cacc_links`` (the paper's base
    and extra links, or one explicit edge list), x seeds. ``duration_s`` None: the
    scenario's own (a ``.sumocfg``'s end). Per-vehicle steps are off by default: every
    table of the study comes from events (trips, detectors, platoons, teleports) and from
    the queue events (halting vehicles per approach lane every second), which cost far
    less than recording every vehicle (benchmarks/sumo.py)."""
    base: dict = {"scenario": scenario, "record_every_s": record_every_s, **(extra or {})}
    if duration_s is not None:
        base["duration_s"] = duration_s
    seed_axis = {"seed": list(seeds)}
    links = [list(x) if isinstance(x, tuple) else x for x in cacc_links]
    return [
        arterial_baseline_spec(seeds, base),
        SweepSpec(
            simulator="sumo", name="arterial-acc",
            base={**base, "kind": "acc", "platoon_links": "none"},
            grid={**seed_axis, "share": list(shares)},
        ),
        SweepSpec(
            simulator="sumo", name="arterial-cacc",
            base={**base, "kind": "cacc"},
            grid={**seed_axis, "share": list(shares), "platoon_links": links},
        ),
    ]  # fmt: skip


def arterial_baseline_spec(seeds: tuple[int, ...], base: dict) -> SweepSpec:
    return SweepSpec(
        simulator="sumo",
        name="arterial-0",
        base={**base, "share": 0.0, "kind": "acc", "platoon_links": "none"},
        grid={"seed": list(seeds)},
    )


def reproduce_arterial(
    data_dir: Path,
    *,
    seeds: tuple[int, ...] = ARTERIAL_SEEDS,
    scenario: str = "arterial",
    duration_s: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: SweepProgress | None = None,
    options: dict | None = None,
    shares: tuple[float, ...] = ARTERIAL_SHARES,
) -> dict[str, pa.Table]:
    """Tables 6 and 7, their seed-to-seed spread, the bottleneck test, the paired
    differences and the verdicts on one scenario (study ``arterial``, or
    ``arterial-<scenario name>`` on an external one), as one resumable sweep.

    A ``.sumocfg`` scenario has no "P" links of the paper: the study runs its 0 % case
    first, chooses the approaches of the most saturated signal from that case's queue table
    (``simulators.sumo.sumocfg.select_platoon_links``, the paper's rule: platoon at the
    bottleneck) and runs CACC with that explicit edge list, which every CACC config records.
    ``options`` are further config fields of every run (``network="repaired"``,
    ``equipped_model="sumo_acc_cacc"``): a study of its own. ``shares``: the equipped shares
    besides 0 % (fewer shares make a cheaper study, with its own id).
    """
    if not shares or any(not 0 < x <= 1 for x in shares):
        raise AcclabError("--share takes values in (0, 1]")
    for seed in seeds:
        if seed < 0:
            raise AcclabError(f"--seed must be >= 0, not {seed}")
    if not seeds:
        raise AcclabError("give at least one --seed")
    if duration_s is None and not scenario.endswith(".sumocfg"):
        duration_s = ARTERIAL_DEFAULTS["duration_s"]
    cacc_links: tuple = ("base", "extra")
    roles: dict[str, str] = {}
    if scenario.endswith(".sumocfg"):
        base = {"scenario": scenario, "record_every_s": 0.0, **(options or {})}
        if duration_s is not None:
            base["duration_s"] = duration_s
        roles.update(run_specs(data_dir, [arterial_baseline_spec(seeds, base)], workers=workers,
                               scheduler=scheduler, progress=progress))  # fmt: skip
        cacc_links = (auto_platoon_links(data_dir, list(roles)),)
    specs = arterial_specs(
        seeds, scenario=scenario, duration_s=duration_s, cacc_links=cacc_links, extra=options,
        shares=tuple(shares),
    )  # fmt: skip
    roles.update(
        run_specs(data_dir, specs, workers=workers, scheduler=scheduler, progress=progress)
    )
    study_id = record_study(
        data_dir, *arterial_study(seeds, scenario, duration_s, options, shares), roles=roles
    )
    return arterial_tables(open_catalog(data_dir, study=study_id))


def auto_platoon_links(data_dir: Path, baseline_batches: list[str]) -> tuple[str, ...]:
    """The approach edges of the most saturated signal in the 0 % runs' queue table."""
    from pipeline.run.engines import select_platoon_links

    con = open_catalog(data_dir, batch_ids=baseline_batches, notice=None)
    rows = run_metric(con, "queue_lengths").to_pylist()
    links = tuple(select_platoon_links(rows))
    if not links:
        raise AcclabError("no saturated signal found in the 0 % runs: give --platoon-links")
    return links


ARTERIAL_DEFAULTS = {
    "seeds": list(ARTERIAL_SEEDS),
    "duration_s": paper.ARTERIAL_DURATION_S,
    "shares": list(ARTERIAL_SHARES),
}


def arterial_study(
    seeds: tuple[int, ...],
    scenario: str,
    duration_s: float | None,
    options: dict | None = None,
    shares: tuple[float, ...] = ARTERIAL_SHARES,
) -> tuple[str, dict, dict, str]:
    """(name, params, defaults, command) of the arterial study on a scenario."""
    params = {"seeds": list(seeds), "duration_s": duration_s, "shares": list(shares)}
    name = "arterial"
    command = STUDY_COMMANDS["arterial"]
    if scenario != "arterial":
        name = "arterial-" + re.sub(r"[^a-z0-9_.-]", "_", Path(scenario).stem.lower())
        command += f" --scenario {scenario}"
    if list(seeds) != ARTERIAL_DEFAULTS["seeds"]:
        command += "".join(f" --seed {s}" for s in seeds)
    if duration_s is not None and duration_s != ARTERIAL_DEFAULTS["duration_s"]:
        command += f" --duration {duration_s:g}"
    if list(shares) != ARTERIAL_DEFAULTS["shares"]:
        command += "".join(f" --share {x:g}" for x in shares)
    for key, value in sorted((options or {}).items()):
        command += " " + format_set(key, value)
        name += "-" + re.sub(r"[^a-z0-9_.-]", "_", str(value).lower())  # e.g. -repaired
    return name, params, ARTERIAL_DEFAULTS, command
