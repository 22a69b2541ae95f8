"""Sections 5 and 6: the SUMO arterial (or a user's scenario), ACC and CACC at 0-75 %.

The cases: 0 %, ACC and CACC at each share, CACC with platoons on each set of platoon
links, x seeds, one resumable sweep per arm. The arms (``arms``, ``--arms``) are ``none``
(0 %), ``acc``, ``cacc_base`` and ``cacc_extra`` (CACC with the paper's "P" and "(P)"
links) and ``cacc_auto``: CACC on the links the bottleneck finder picks from the study's
0 % runs (``select_platoon_links``, the paper's rule: platoon at the bottleneck: the
approaches of the most saturated signal in the 0 % case's queue table; the study runs its
0 % case first, and every CACC config records the explicit edge list). A scenario that
declares the base and extra link sets (the generated arterial, the authors' North Bethesda
directory, an ``acclab.json``) runs none, acc, cacc_base and cacc_extra by default; any
other runs none, acc and cacc_auto. ``platoon_links`` (``--platoon-links``, or ``--set
platoon_links=...``) gives the CACC arm's links itself: an edge list, ``base`` / ``extra``
where the scenario declares them, or ``auto``. Arms that share a configuration share its
batches: a study of fewer arms or more seeds reuses every batch another study stored.
Read: Tables 6 and 7, their seed-to-seed spread, the bottleneck test, the paired same-seed
differences, the verdicts, the mechanism tables and, with cacc_auto beside cacc_base, the
paired difference of the finder's links to the base links.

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
LINK_KEYWORDS = ("base", "extra")  # the paper's P links, where a scenario declares them
ARMS = ("none", "acc", "cacc_base", "cacc_extra", "cacc_auto")  # in running order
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
    "signal_performance": "no stop-bar presence or advance detectors in these runs (the "
    "controller view is off)",
    "paired": "no same-seed pairs of trips on routes A and B",
    "verdicts": "no paired differences to judge",
    "verdict_summary": "no paired differences to judge",
    "segment_delays": "no edge exits of routes A and B (runs without edge_exits)",
    "approach_service": "no signalized approach with edge exits in these runs",
    "platoon_participation": "no CACC runs",
    "saturation_pairs": "no queue discharging at a stop-bar detector",
    "auto_links": "no CACC runs with the finder's links beside the base links (arm cacc_auto)",
    "why": "no edge exits of routes A and B to explain",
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
    """``platoon_links`` as given: None (the arms' own), ``auto`` (the finder's choice),
    ``base`` or ``extra``, or edge ids (a comma-separated text, a number, a list): strings
    always."""
    if value is None:
        return None
    if isinstance(value, str) and value.strip() in (*LINK_KEYWORDS, "auto"):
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


def scenario_link_sets(scenario: str) -> tuple[str, ...]:
    """The link sets (base, extra) the scenario declares (nothing is run)."""
    from pipeline.run.engines import scenario_link_sets as read

    return read(scenario)


def _arms(value: Any, scenario: str, links: str | tuple[str, ...] | None) -> tuple[str, ...]:
    """The arms as given (a comma-separated text or a list), else the scenario's default:
    none, acc and the CACC arms of its links (see the module docstring)."""
    if value is None:
        if links == "auto":
            return ("none", "acc", "cacc_auto")
        if links is not None:
            return ("none", "acc", "cacc_base")
        has_sets = scenario == GENERATED or "base" in scenario_link_sets(scenario)
        return ARMS[:4] if has_sets else ("none", "acc", "cacc_auto")
    items = value.split(",") if isinstance(value, str) else list(value)
    arms = [str(a).strip() for a in items if str(a).strip()]
    unknown = sorted(set(arms) - set(ARMS))
    if unknown:
        raise ValueError(f"unknown arm {unknown[0]!r} (arms: {', '.join(ARMS)})")
    if len(set(arms)) != len(arms):
        raise ValueError("an arm is given twice")
    if links == "auto" and {"cacc_base", "cacc_extra"} & set(arms):
        raise ValueError("with platoon_links auto the CACC arm is cacc_auto")
    if links not in (None, "auto") and {"cacc_extra", "cacc_auto"} & set(arms):
        raise ValueError("with platoon_links the CACC arm is cacc_base (those links)")
    needs_sets = links is None and {"cacc_base", "cacc_extra"} & set(arms)
    if needs_sets and scenario != GENERATED and "base" not in scenario_link_sets(scenario):
        raise ValueError(
            "cacc_base and cacc_extra need a scenario that declares base and extra links "
            "(an acclab.json does); use cacc_auto or give platoon_links"
        )
    return tuple(a for a in ARMS if a in arms)  # running order


class ArterialParams(StudyParams):
    scenario: str = GENERATED
    scenario_digest: str | None = None  # computed from the scenario's files
    seeds: tuple[int, ...] = Field(SEEDS, min_length=1)
    duration_s: float | None = paper.ARTERIAL_DURATION_S
    shares: tuple[float, ...] = Field(paper.ARTERIAL_SHARES, min_length=1)
    platoon_links: str | tuple[str, ...] | None = None
    arms: tuple[str, ...] | None = None  # resolved by _resolve: never None once validated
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
            sets = scenario_link_sets(scenario)
            links = values["platoon_links"]
            if links in LINK_KEYWORDS and "base" not in sets:
                raise ValueError(
                    f"platoon_links {links!r}: this scenario declares no base and extra "
                    "links (an acclab.json does); give edge ids of this scenario, or auto"
                )
            values["scenario_digest"] = scenario_digest(scenario)
        else:
            values["scenario_digest"] = None
            if values.get("duration_s") is None:
                values["duration_s"] = paper.ARTERIAL_DURATION_S
        values["scenario"] = scenario
        values["arms"] = _arms(values.get("arms"), scenario, values["platoon_links"])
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


def _cacc_links(params: ArterialParams, auto: tuple[str, ...] | None) -> list[str | list[str]]:
    """The ``platoon_links`` value of each CACC arm of the study, in arm order."""
    given = params.platoon_links
    out: list[str | list[str]] = []
    for arm in params.arms or ():
        if arm == "cacc_base":
            if given is None or isinstance(given, str):
                out.append(given or "base")
            else:
                out.append(list(given))
        elif arm == "cacc_extra":
            out.append("extra")
        elif arm == "cacc_auto":
            assert auto is not None
            out.append(list(auto))
    return out


def specs(
    params: ArterialParams, cacc_links: list[str | list[str]] | None = None
) -> list[SweepSpec]:
    """The sweeps of the study's arms: 0 %, ACC x shares, CACC x shares x each of
    ``cacc_links`` (default: the arms' own links; cacc_auto needs them given), x seeds.
    Per-vehicle steps are off: every table of the study comes from events (trips,
    detectors, platoons, teleports, edge exits) and the queue events, which cost far less
    (benchmarks/sumo.py)."""
    if cacc_links is None:
        cacc_links = _cacc_links(params, None)
    base = _base(params)
    seeds = {"seed": list(params.seeds)}
    out = [baseline_spec(params)] if "none" in (params.arms or ()) else []
    if "acc" in (params.arms or ()):
        out.append(SweepSpec(
            simulator="sumo", name="arterial-acc",
            base={**base, "kind": "acc", "platoon_links": "none"},
            grid={**seeds, "share": list(params.shares)},
        ))  # fmt: skip
    if cacc_links:
        out.append(SweepSpec(
            simulator="sumo", name="arterial-cacc",
            base={**base, "kind": "cacc"},
            grid={**seeds, "share": list(params.shares), "platoon_links": cacc_links},
        ))  # fmt: skip
    return out


def plan(execution: Execution, params: ArterialParams) -> Plan:
    """The 0 % runs first when the finder needs them, then every arm's sweep."""
    roles: dict[str, str] = {}
    auto = None
    if "cacc_auto" in (params.arms or ()):
        roles.update(execution.sweeps([baseline_spec(params)]))
        auto = auto_platoon_links(execution.data_dir, list(roles))
    todo = specs(params, _cacc_links(params, auto))
    if auto is not None:  # the 0 % runs are stored already
        todo = [s for s in todo if s.name != baseline_spec(params).name]
    roles.update(execution.sweeps(todo))
    return Plan(roles, detail={"auto_links": list(auto)} if auto is not None else None)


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
        seeds = list(params.seeds)
        if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
            out.append(f"--seeds {seeds[0]}-{seeds[-1]}")  # as the README writes a range
        else:
            out += [f"--seed {s}" for s in seeds]
    shown_default = None if params.external else default.duration_s
    if params.duration_s is not None and params.duration_s != shown_default:
        out.append(f"--duration {params.duration_s:g}")
    if tuple(params.shares) != default.shares:
        out += [f"--share {x:g}" for x in params.shares]
    links = params.platoon_links
    if links is not None:
        out.append(f"--platoon-links {links if isinstance(links, str) else ','.join(links)}")
    if params.arms is not None and tuple(params.arms) != _arms(None, params.scenario, links):
        out.append(f"--arms {','.join(params.arms)}")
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
        "segment_delays",
        "approach_service",
        "platoon_participation",
        "saturation_pairs",
        "auto_links_summary",
    ),
    figures=("queues", "travel-times", "paired-differences", "signal-performance"),
    report_sections=("table6", "table7", "verdicts", "mechanism"),
    flags=flags,
    study_name=study_name,
    param_flags={
        "seeds": "--seed",
        "shares": "--share",
        "duration_s": "--duration",
        "scenario": "--scenario",
        "platoon_links": "--platoon-links",
        "arms": "--arms",
        "options": "--set",
    },
)
