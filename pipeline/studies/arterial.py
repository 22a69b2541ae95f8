"""Sections 5 and 6: the SUMO arterial (or a user's scenario), ACC and CACC at 0-75 %.

The cases: 0 %, ACC and CACC at each share, CACC with platoons on each set of platoon
links, x seeds, one resumable sweep per arm. On the generated arterial the platoon links
are the paper's base and extra "P" links; on a user's scenario (a ``.sumocfg`` or a
directory) the study first runs its 0 % case and chooses the approaches of the most
saturated signal from that case's queue table (``simulators.sumo.sumocfg
.select_platoon_links``, the paper's rule: platoon at the bottleneck), and runs CACC with
that explicit edge list, which every CACC config records. ``platoon_links`` (``--platoon-
links``, or ``--set platoon_links=...``) bypasses the choice: an edge list, or ``base`` /
``extra`` on the generated arterial. Read: Tables 6 and 7, their seed-to-seed spread, the
bottleneck test, the paired same-seed differences and the verdicts.

Study names: ``arterial`` on the generated arterial (``arterial-<values>`` with ``options``),
``arterial-<directory>-<file>`` on a scenario; its id adds a digest of the parameters, which
hold the scenario's path and the digest of its files' content, so two scenarios (two
``run.sumocfg`` in different directories, or one file edited) never share a study id.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator, model_validator

from pipeline.analysis import paper, tables
from pipeline.errors import AcclabError
from pipeline.run.assignments import format_set
from pipeline.run.sweep import SweepSpec
from pipeline.sql.catalog import open_catalog
from pipeline.sql.loader import run_metric
from pipeline.studies.base import Execution, Plan, StudyDefinition, StudyParams

SEEDS: tuple[int, ...] = tuple(range(1, 11))  # 10 seeds: 3 cannot resolve the differences
GENERATED = "arterial"  # the scenario name of the generated arterial
LINK_KEYWORDS = ("base", "extra")  # the paper's P links, on the generated arterial only
# fields every run's config gets from the study itself, never from ``options``
STUDY_FIELDS = ("scenario", "seed", "share", "kind", "duration_s", "replicates")

# Why a table of the study can be empty, said beside it instead of an empty grid.
EMPTY_REASONS = {
    "table6_travel_times": "no trips on routes A and B: the table groups by the routes of an "
    "acclab.json, which this scenario does not have",
    "table7_platoon_links": "no CACC trips on routes A and B with platoons on the base and "
    "the extra links (both arms of the generated arterial)",
    "route_travel_times": "no arrived trips in these runs",
    "route_platoon_links": "no CACC trips with platoons on both the base and the extra links",
    "spread": "no trips on routes A and B",
    "bottleneck": "no signal with a queue in these runs",
    "paired": "no same-seed pairs of trips on routes A and B",
    "verdicts": "no paired differences to judge",
    "verdict_summary": "no paired differences to judge",
}


def _slug(text: str, size: int = 24) -> str:
    return re.sub(r"[^a-z0-9_.-]", "_", text.lower()).strip("._-")[:size] or "x"


def scenario_digest(scenario: str) -> str:
    """12 hex digits of the content of every input file of a scenario (the files a run's
    identity covers: network, routes, additionals, the ``.sumocfg`` itself)."""
    from eventlog.identity import files_digest
    from pipeline.run.runner import build_config

    config = build_config("sumo", {"scenario": scenario, "share": 0.0, "kind": "acc",
                                   "platoon_links": "none"})  # fmt: skip
    return files_digest(tuple(config.input_files()))[:12]


def _edges(value: Any) -> str | tuple[str, ...] | None:
    """``platoon_links`` as given: None or ``auto`` (the study's choice), ``base`` or
    ``extra``, or edge ids (a comma-separated text, a number, a list): strings always."""
    if value is None or value == "auto":
        return None
    if isinstance(value, str) and value.strip() in LINK_KEYWORDS:
        return value.strip()
    if isinstance(value, str | int):
        edges = tuple(e.strip() for e in str(value).split(",") if e.strip())
    elif isinstance(value, list | tuple):
        edges = tuple(str(e).strip() for e in value if str(e).strip())
    else:
        raise ValueError(f"platoon_links takes edge ids, base or extra, not {value!r}")
    if not edges or "none" in edges:
        raise ValueError("platoon_links: give edge ids (a CACC study needs platoon links)")
    return edges


class ArterialParams(StudyParams):
    scenario: str = GENERATED
    scenario_digest: str | None = None  # computed from the scenario's files
    seeds: tuple[int, ...] = Field(SEEDS, min_length=1)
    duration_s: float | None = paper.ARTERIAL_DURATION_S
    shares: tuple[float, ...] = Field(paper.ARTERIAL_SHARES, min_length=1)
    platoon_links: str | tuple[str, ...] | None = None
    options: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _resolve(cls, values: Any) -> Any:
        if not isinstance(values, dict):
            return values
        values = dict(values)
        options = dict(values.get("options") or {})
        if "platoon_links" in options:
            if values.get("platoon_links") is not None:
                raise ValueError("platoon_links is given as an option and as --set: give it once")
            values["platoon_links"] = options.pop("platoon_links")
        values["options"] = options
        values["platoon_links"] = _edges(values.get("platoon_links"))
        scenario = str(values.get("scenario") or GENERATED)
        if scenario != GENERATED:
            path = Path(scenario).expanduser()
            if not (path.is_dir() or (path.suffix == ".sumocfg" and path.is_file())):
                raise ValueError(f"scenario {scenario} is neither a directory nor a .sumocfg file")
            scenario = str(path.resolve())
            if "duration_s" not in values:
                values["duration_s"] = None  # the scenario's own end
            if isinstance(values["platoon_links"], str):
                raise ValueError(
                    f"platoon_links {values['platoon_links']!r}: the base and extra links "
                    "exist on the generated arterial only; give edge ids of this scenario"
                )
            values["scenario_digest"] = scenario_digest(scenario)
        else:
            values["scenario_digest"] = None
            if values.get("duration_s") is None:
                values["duration_s"] = paper.ARTERIAL_DURATION_S
        values["scenario"] = scenario
        return values

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, seeds: tuple[int, ...]) -> tuple[int, ...]:
        for seed in seeds:
            if seed < 0:
                raise ValueError(f"a seed must be 0 or more, not {seed}")
        if len(set(seeds)) != len(seeds):
            raise ValueError("a seed is given twice")
        return seeds

    @field_validator("shares")
    @classmethod
    def _shares(cls, shares: tuple[float, ...]) -> tuple[float, ...]:
        if any(not 0 < x <= 1 for x in shares):
            raise ValueError("shares take values in (0, 1]")
        if len(set(shares)) != len(shares):
            raise ValueError("a share is given twice")
        return shares

    @field_validator("duration_s")
    @classmethod
    def _duration(cls, duration_s: float | None) -> float | None:
        if duration_s is not None and not duration_s > 0:
            raise ValueError(f"the duration must be more than 0 s, not {duration_s:g}")
        return duration_s

    @field_validator("options")
    @classmethod
    def _options(cls, options: dict[str, Any]) -> dict[str, Any]:
        taken = sorted(set(options) & set(STUDY_FIELDS))
        if taken:
            raise ValueError(f"{taken[0]} is set by the study itself, not by --set")
        return options

    @property
    def external(self) -> bool:
        return self.scenario != GENERATED


def _base(params: ArterialParams) -> dict[str, Any]:
    base: dict[str, Any] = {"scenario": params.scenario, "record_every_s": 0.0,
                            **params.options}  # fmt: skip
    if params.duration_s is not None:
        base["duration_s"] = params.duration_s
    return base


def baseline_spec(params: ArterialParams) -> SweepSpec:
    return SweepSpec(
        simulator="sumo",
        name="arterial-0",
        base={**_base(params), "share": 0.0, "kind": "acc", "platoon_links": "none"},
        grid={"seed": list(params.seeds)},
    )


def specs(params: ArterialParams, cacc_links: list[str | list[str]]) -> list[SweepSpec]:
    """0 %, ACC and CACC x shares, CACC with each of ``cacc_links``, x seeds. Per-vehicle
    steps are off: every table of the study comes from events (trips, detectors, platoons,
    teleports) and the queue events, which cost far less (benchmarks/sumo.py)."""
    base = _base(params)
    seeds = {"seed": list(params.seeds)}
    return [
        baseline_spec(params),
        SweepSpec(
            simulator="sumo", name="arterial-acc",
            base={**base, "kind": "acc", "platoon_links": "none"},
            grid={**seeds, "share": list(params.shares)},
        ),
        SweepSpec(
            simulator="sumo", name="arterial-cacc",
            base={**base, "kind": "cacc"},
            grid={**seeds, "share": list(params.shares), "platoon_links": cacc_links},
        ),
    ]  # fmt: skip


def auto_platoon_links(data_dir: Path, baseline_batches: list[str]) -> tuple[str, ...]:
    """The approach edges of the most saturated signal in the 0 % runs' queue table."""
    from pipeline.run.engines import select_platoon_links

    con = open_catalog(data_dir, batch_ids=baseline_batches, notice=None)
    rows = run_metric(con, "queue_lengths").to_pylist()
    links = tuple(select_platoon_links(rows))
    if not links:
        raise AcclabError(
            "no saturated signal found in the 0 % runs: choose the platoon links yourself "
            "with --platoon-links EDGE,EDGE (edge ids of the scenario's network)"
        )
    return links


def plan(execution: Execution, params: ArterialParams) -> Plan:
    links = params.platoon_links
    roles: dict[str, str] = {}
    if links is None and params.external:
        roles.update(execution.sweeps([baseline_spec(params)]))
        links = auto_platoon_links(execution.data_dir, list(roles))
    if links is None:
        arms: list[str | list[str]] = list(LINK_KEYWORDS)
    else:
        arms = [links if isinstance(links, str) else list(links)]
    roles.update(execution.sweeps(specs(params, arms)))
    return Plan(roles)


def study_name(params: ArterialParams) -> str:
    name = "arterial"
    if params.external:
        path = Path(params.scenario)
        folder = path.parent
        stem = path.stem if path.suffix == ".sumocfg" else path.name
        name += f"-{_slug(folder.name, 16)}-{_slug(stem)}"
    for _key, value in sorted(params.options.items()):
        name += "-" + _slug(str(value))  # e.g. arterial-repaired
    return name[:64].rstrip("._-")


def flags(params: ArterialParams) -> list[str]:
    default = ArterialParams()
    out = []
    if params.external:
        out.append(f"--scenario {params.scenario}")
    if tuple(params.seeds) != default.seeds:
        out += [f"--seed {s}" for s in params.seeds]
    shown_default = None if params.external else default.duration_s
    if params.duration_s is not None and params.duration_s != shown_default:
        out.append(f"--duration {params.duration_s:g}")
    if tuple(params.shares) != default.shares:
        out += [f"--share {x:g}" for x in params.shares]
    links = params.platoon_links
    if links is not None:
        out.append(f"--platoon-links {links if isinstance(links, str) else ','.join(links)}")
    out += [format_set(k, v) for k, v in sorted(params.options.items())]
    return out


DEFINITION = StudyDefinition(
    name="arterial",
    verb="reproduce arterial",
    params=ArterialParams,
    plan=plan,
    read=lambda con, _study_id: tables.arterial_tables(con),
    views=(
        "travel_times",
        "platoon_links",
        "travel_time_spread",
        "queue_lengths",
        "paired_travel_times",
        "paired_summary",
        "route_trips",
    ),
    figures=("queues", "travel-times", "paired-differences"),
    report_sections=("table6", "table7", "verdicts"),
    flags=flags,
    study_name=study_name,
    param_flags={
        "seeds": "--seed",
        "shares": "--share",
        "duration_s": "--duration",
        "scenario": "--scenario",
        "platoon_links": "--platoon-links",
        "options": "--set",
    },
)
