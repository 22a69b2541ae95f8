"""Reproductions of the paper's tables: run what is missing, then read the metric SQL.

Each reproduction is a *study* (``pipeline.studies``): it runs (or finds) its batches,
records exactly which batches it consists of, and reads its tables through a catalog
restricted to that study, so no run of another experiment can enter its numbers.

``reproduce_throughput`` is the paper's Table 3: Gipps, IIDM, Helly x free road, red light
x a_max 0.8, 1.5, 2.5, vehicles through the first signal in the first 60 s of green. The
runs simulate 65 s so that the first vehicle *not* counted is visible too: several cells
sit within half a second of the cut-off (NOTES.md).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import duckdb
import pyarrow as pa

from pipeline import studies
from pipeline.catalog import open_catalog
from pipeline.errors import AcclabError
from pipeline.queries import run_sql
from pipeline.runner import build_config, run_batch
from pipeline.sweep import Progress as SweepProgress
from pipeline.sweep import SweepSpec, run_sweep

MODELS = ("gipps", "iidm", "helly")
EXPERIMENTS = ("free_road", "red_light")
A_MAX_VALUES = (0.8, 1.5, 2.5)

# paper Table 3 (vehicles per minute through the first signal)
PAPER_TABLE3: dict[tuple[float, str, str], int] = {}
for _a, _exp, _vals in [
    (0.8, "free_road", (23, 20, 20)),
    (0.8, "red_light", (20, 19, 20)),
    (1.5, "free_road", (26, 23, 22)),
    (1.5, "red_light", (22, 21, 21)),
    (2.5, "free_road", (27, 24, 23)),
    (2.5, "red_light", (22, 22, 22)),
]:
    for _m, _v in zip(MODELS, _vals, strict=True):
        PAPER_TABLE3[(_a, _exp, _m)] = _v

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


def table3(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """Table 3 from a catalog over the ``table3`` study."""
    _register_paper_table3(con)
    return run_sql(
        con,
        """
        select r.a_max, r.experiment, r.model, t.vehicles as ours, p.paper,
               t.vehicles = p.paper as match, t.last_in_window_s, t.first_after_window_s,
               r.run_id
        from throughput t
        join runs r using (run_id)
        join _paper_table3 p using (a_max, experiment, model)
        where t.detector = 'x0'
        order by r.a_max, r.experiment, list_position(['gipps', 'iidm', 'helly'], r.model)
        """,
    )


def _register_paper_table3(con: duckdb.DuckDBPyConnection) -> None:
    con.register(
        "_paper_table3",
        pa.table(
            {
                "a_max": [k[0] for k in PAPER_TABLE3],
                "experiment": [k[1] for k in PAPER_TABLE3],
                "model": [k[2] for k in PAPER_TABLE3],
                "paper": list(PAPER_TABLE3.values()),
            }
        ),
    )


def table3_note(table: pa.Table) -> str:
    """The sentence under Table 3, computed from the table it describes."""
    rows = table.to_pylist()
    n_match = sum(1 for r in rows if r["match"])
    text = f"{n_match} of {len(rows)} cells equal the paper."
    for r in rows:
        if r["match"]:
            continue
        after = r["first_after_window_s"]
        last = r["last_in_window_s"]
        if r["ours"] < r["paper"] and after is not None:
            why = f"the next vehicle crosses at {after:.2f} s, after the 60 s window"
        elif r["ours"] > r["paper"] and last is not None:
            why = f"our last counted vehicle crosses at {last:.2f} s"
        else:
            why = "see first_after_window_s"
        text += (
            f" {r['model'].capitalize()}, {r['experiment'].replace('_', ' ')}, a_max "
            f"{r['a_max']:g}: {r['ours']} where the paper prints {r['paper']} ({why})."
        )
    close = [
        r for r in rows
        if (r["first_after_window_s"] is not None and r["first_after_window_s"] - 60 < 0.5)
        or (r["last_in_window_s"] is not None and 60 - r["last_in_window_s"] < 0.5)
    ]  # fmt: skip
    if close:
        text += (
            f" {len(close)} cell(s) have a crossing within 0.5 s of the 60 s cut-off, where a "
            "small change of convention moves a count by one."
        )
    return text


# ---------------------------------------------------------------- penetration (section 4)

SHARES = (0.1, 0.25, 0.5, 0.75, 0.9)
KINDS = ("acc", "cacc")


def penetration_specs(
    orderings: int = 100, seed: int = 0, record_every: int = 0, a_max: float = 1.5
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


PENETRATION_DEFAULTS = {"orderings": 100, "seed": 0, "record_every": 0, "a_max": 1.5}


def reproduce_penetration(
    data_dir: Path,
    *,
    orderings: int = 100,
    seed: int = 0,
    record_every: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: SweepProgress | None = None,
) -> pa.Table:
    """Median and quartiles per case beside the equilibrium curve f(lambda) (study
    ``penetration``, or ``penetration-<digest>`` with other parameters)."""
    params = {"orderings": orderings, "seed": seed, "record_every": record_every, "a_max": 1.5}
    specs = penetration_specs(orderings, seed, record_every)
    roles = run_specs(data_dir, specs, workers=workers, scheduler=scheduler, progress=progress)
    command = _command("penetration", params, PENETRATION_DEFAULTS)
    study_id = record_study(data_dir, "penetration", params, PENETRATION_DEFAULTS, command, roles)
    return penetration_table(open_catalog(data_dir, study=study_id))


def penetration_table(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """The penetration table from a catalog over one penetration study."""
    return run_sql(
        con,
        """
        select p.experiment, p.kind, p.share, p.model, p.orderings, p.median, p.q1, p.q3,
               p.min, p.max, e.flow_free_vpm as equilibrium_vpm,
               e.capacity_vpm as link_capacity_vpm, e.flow_vpm as bound_vpm, p.seeds,
               p.case_id
        from penetration p
        left join equilibrium e
          on e.experiment = p.experiment and e.kind = p.kind
         and round(e.share * 100) = round(p.share * 100)
        order by p.experiment, p.kind, p.share,
                 list_position(['gipps', 'iidm', 'helly'], p.model)
        """,
    )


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

ORDERING_SHARES = (0.25, 0.5)
PLACEMENTS = ("head", "tail", "interleave", "random")


def ordering_specs(orderings: int = 100, seed: int = 0) -> list[SweepSpec]:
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
        SweepSpec(name="penetration-0", base={**base, "share": 0.0, "a_max_mps2": 1.5},
                  grid={"model": list(MODELS), "experiment": list(EXPERIMENTS)}, replicates=1),
    ]  # fmt: skip


ORDERING_DEFAULTS = {"orderings": 100, "seed": 0}


def reproduce_ordering(
    data_dir: Path,
    *,
    orderings: int = 100,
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


def ordering_table(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """The ordering table from a catalog over one ordering study."""
    return run_sql(
        con,
        """
        with p as (select * from penetration where share > 0),
        base as (select experiment, model, median as baseline from penetration
                 where share = 0 and kind = 'acc'),
        wide as (
            select experiment, model, kind, share,
                max(median) filter (where placement = 'head') as head,
                max(median) filter (where placement = 'tail') as tail,
                max(median) filter (where placement = 'interleave') as interleave,
                max(median) filter (where placement = 'random') as random_median,
                max(q1) filter (where placement = 'random') as random_q1,
                max(q3) filter (where placement = 'random') as random_q3
            from p group by all
        ),
        checks as (
            select w.*, b.baseline,
                -- the paper: 25 % at the head beats 50 % at the tail
                (select h.head from wide h where h.experiment = w.experiment
                   and h.model = w.model and h.kind = w.kind and h.share = 0.25)
                > (select t.tail from wide t where t.experiment = w.experiment
                   and t.model = w.model and t.kind = w.kind and t.share = 0.5)
                    as head25_beats_tail50,
                -- the paper: interleaved CACC gains nothing over interleaved ACC
                w.interleave - (select a.interleave from wide a where a.experiment = w.experiment
                   and a.model = w.model and a.kind = 'acc' and a.share = w.share)
                    as interleave_gain_over_acc
            from wide w join base b using (experiment, model)
        )
        select * from checks
        order by experiment, list_position(['gipps', 'iidm', 'helly'], model), kind, share
        """,
    )


# ---------------------------------------------------------------- macro vs micro (section 3)


def macro_configs() -> list[tuple[str, dict]]:
    """(variant, overrides) of every macro run of the comparison."""
    from simulators.macro.config import PAPER_LITERAL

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


def macro_table(con: duckdb.DuckDBPyConnection, study_id: str = "macro") -> pa.Table:
    """Micro vs macro from a catalog over the ``macro`` study: each cell is the one batch
    whose role in the study says what it is (``default/...``, ``paper_literal/...``,
    ``micro/...``)."""
    _register_paper_table3(con)
    return run_sql(
        con,
        """
        with roles as (
            select batch_id, split_part(role, '/', 1) as variant
            from study_batches where study_id = $study_id
        ),
        micro as (
            select r.model, r.a_max, t.vehicles
            from throughput t join runs r using (run_id) join roles using (batch_id)
            where roles.variant = 'micro' and t.detector = 'x0'
        ),
        macro as (
            select r.model, r.a_max,
                max(m.vehicles) filter (where roles.variant = 'default') as macro_default,
                max(m.vehicles) filter (where roles.variant = 'paper_literal')
                    as macro_paper_literal,
                count(*) as n_runs
            from macro_throughput m join runs r using (run_id) join roles using (batch_id)
            group by all
        )
        select m.model, m.a_max, p.paper as paper_micro, m.vehicles as micro,
               c.macro_default, c.macro_paper_literal,
               c.macro_default - m.vehicles as default_minus_micro
        from micro m
        join macro c using (model, a_max)
        join _paper_table3 p on p.model = m.model and p.a_max = m.a_max
         and p.experiment = 'red_light'
        order by m.a_max, list_position(['gipps', 'iidm', 'helly'], m.model)
        """,
        params={"study_id": study_id},
    )


# ---------------------------------------------------------------- SUMO arterial (sections 5-6)

ARTERIAL_SHARES = (0.25, 0.5, 0.75)


def arterial_specs(
    seeds: tuple[int, ...] = (1, 2, 3),
    *,
    scenario: str = "arterial",
    duration_s: float = 3600.0,
    record_every_s: float = 1.0,
) -> list[SweepSpec]:
    """0 %, ACC and CACC x 25/50/75 %, CACC with base and extra platoon links, x seeds."""
    base = {"scenario": scenario, "duration_s": duration_s, "record_every_s": record_every_s}
    seed_axis = {"seed": list(seeds)}
    return [
        SweepSpec(
            simulator="sumo", name="arterial-0",
            base={**base, "share": 0.0, "kind": "acc", "platoon_links": "none"},
            grid=seed_axis,
        ),
        SweepSpec(
            simulator="sumo", name="arterial-acc",
            base={**base, "kind": "acc", "platoon_links": "none"},
            grid={**seed_axis, "share": list(ARTERIAL_SHARES)},
        ),
        SweepSpec(
            simulator="sumo", name="arterial-cacc",
            base={**base, "kind": "cacc"},
            grid={**seed_axis, "share": list(ARTERIAL_SHARES),
                  "platoon_links": ["base", "extra"]},
        ),
    ]  # fmt: skip


def reproduce_arterial(
    data_dir: Path,
    *,
    seeds: tuple[int, ...] = (1, 2, 3),
    scenario: str = "arterial",
    duration_s: float = 3600.0,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: SweepProgress | None = None,
) -> dict[str, pa.Table]:
    """Tables 6 and 7, their seed-to-seed spread, and the bottleneck test, on one scenario
    (study ``arterial``, or ``arterial-<scenario directory name>`` on an external one)."""
    for seed in seeds:
        if seed < 0:
            raise AcclabError(f"--seed must be >= 0, not {seed}")
    specs = arterial_specs(seeds, scenario=scenario, duration_s=duration_s)
    roles = run_specs(data_dir, specs, workers=workers, scheduler=scheduler, progress=progress)
    study_id = record_study(data_dir, *arterial_study(seeds, scenario, duration_s), roles=roles)
    return arterial_tables(open_catalog(data_dir, study=study_id))


ARTERIAL_DEFAULTS = {"seeds": [1, 2, 3], "duration_s": 3600.0}


def arterial_study(
    seeds: tuple[int, ...], scenario: str, duration_s: float
) -> tuple[str, dict, dict, str]:
    """(name, params, defaults, command) of the arterial study on a scenario."""
    params = {"seeds": list(seeds), "duration_s": duration_s}
    name = "arterial"
    command = STUDY_COMMANDS["arterial"]
    if scenario != "arterial":
        name = f"arterial-{Path(scenario).name.lower()}"
        command += f" --scenario-dir {scenario}"
    if list(seeds) != ARTERIAL_DEFAULTS["seeds"]:
        command += "".join(f" --seed {s}" for s in seeds)
    if duration_s != ARTERIAL_DEFAULTS["duration_s"]:
        command += f" --duration {duration_s:g}"
    return name, params, ARTERIAL_DEFAULTS, command


def arterial_tables(con: duckdb.DuckDBPyConnection) -> dict[str, pa.Table]:
    """Tables 6 and 7, the spread and the bottleneck test from a catalog over one study."""
    return {
        "table6_travel_times": run_sql(con, "select * from travel_times"),
        "table7_platoon_links": run_sql(con, "select * from platoon_links"),
        "spread": run_sql(
            con,
            "select * from travel_time_spread where class = 'all' and route in ('A', 'B')",
        ),
        "bottleneck": run_sql(
            con,
            """
            select r.kind, cast(round(r.share * 100) as integer) as share_pct,
                   coalesce(json_extract_string(r.config_json, '$.platoon_links'), 'none')
                       as links,
                   q.tls, q.approach, count(distinct q.run_id) as runs, count(*) as cycles,
                   avg(case when q.clears then 1.0 else 0.0 end) as share_cleared,
                   max(q.uncleared_streak) as longest_uncleared_streak,
                   max(q.max_halting_veh) as max_halting_veh
            from queue_lengths q join runs r using (run_id)
            group by all
            having avg(case when q.clears then 1.0 else 0.0 end) < 1
            order by kind, share_pct, links, share_cleared
            """,
        ),
    }
