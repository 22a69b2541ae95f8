"""What one run needs before SUMO starts: scenario, vehicle classes, files, command line."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from eventlog.identity import run_id_for
from simulators.sumo.build import build_scenario
from simulators.sumo.classes import vehicle_classes
from simulators.sumo.config import SumoConfig
from simulators.sumo.errors import ScenarioError
from simulators.sumo.observations import ControllerView
from simulators.sumo.outputs import edge_of
from simulators.sumo.render import (
    DETECTOR_SETBACK_M,
    detector_xml,
    route_xml,
    scenario_route_xml,
)
from simulators.sumo.scenario import Scenario, Trip

# The SUMO options of the paper's runs (acclab's own scenarios, and a .sumocfg run with
# vehicle_types "paper"); a .sumocfg run with its own vehicle types takes the scenario's
# options instead (simulators.sumo.sumocfg).
PAPER_OPTIONS = ("--ignore-junction-blocker", "10", "--lanechange.overtake-right", "true")


@dataclass(frozen=True)
class RunSetup:
    """Everything one run needs before SUMO starts (the scenario builder's value).

    ``enabled`` is the set of platoon edges the manager acts on, ``None`` when the run has no
    manager (ACC runs, ``platoon_links="none"``). ``classes`` is the class of every vehicle
    of the trip list; the loop adds vehicles SUMO creates itself (as ``ordinary``), which is
    why it is a (mutable) dict inside the frozen value. The ``*_every`` and ``period`` fields
    are in steps (0 = never). ``cmd`` is SUMO's command line; the files it names live in
    ``tmp_dir``, which the caller owns."""

    config: SumoConfig
    replicate: int
    seed: int
    run_id: str
    scenario: Scenario
    enabled: list[str] | None
    trips: dict[str, Trip]
    classes: dict[str, str]
    dt_s: float
    record_every: int
    queue_every: int
    period: int
    queue_lanes: list[tuple[str, str]]
    det_out: Path
    det_where: dict[str, str]
    errors_log: Path
    stats_file: Path
    cmd: tuple[str, ...]
    view: ControllerView


def build_setup(
    config: SumoConfig, replicate: int, tmp_dir: Path, extra_args: tuple[str, ...] = ()
) -> RunSetup:
    """Network, routes, detectors and SUMO's command line of one run; writes the route and
    detector files into ``tmp_dir``."""
    seed = config.seed + replicate
    scenario = build_scenario(config, seed)
    links = scenario.platoon_edges(config.platoon_links)  # validated for every kind
    # No manager at all for ACC runs and for platoon_links "none" (the bare run).
    enabled = links if config.kind == "cacc" and links else None
    classes = vehicle_classes(scenario.trips, seed, config.share, config.kind)
    dt = config.step_length_s
    routes = tmp_dir / "routes.rou.xml"
    if scenario.routes_xml is not None:  # a .sumocfg with its own vehicle types
        routes.write_bytes(scenario_route_xml(config, scenario.routes_xml, classes))
        own_options: tuple[str, ...] = scenario.sumo_options
    else:  # every vehicle is one of acclab's cars, with the paper's SUMO options
        routes.write_text(route_xml(config, scenario.trips, classes))
        own_options = PAPER_OPTIONS
    det_out = tmp_dir / "detectors.out.xml"
    det_xml, det_where = detector_xml(scenario, det_out)
    add = tmp_dir / "detectors.add.xml"
    add.write_text(det_xml)
    errors_log = tmp_dir / "errors.log"
    stats_file = tmp_dir / "statistics.xml"
    view = ControllerView.plan(
        config,
        [(s.tls_id, s.in_lanes) for s in scenario.signals],
        tmp_dir,
        DETECTOR_SETBACK_M,
        det_out,
        scenario.begin_s,
    )
    cmd = (
        "sumo",
        "-n",
        str(scenario.net_file),
        "-r",
        str(routes),
        "-a",
        ",".join(
            [str(add), *(str(f) for f in view.additional), *map(str, scenario.additional_files)]
        ),
        "--step-length",
        f"{dt}",
        "--begin",
        f"{scenario.begin_s:g}",
        "--end",
        f"{scenario.begin_s + config.max_time_s}",
        "--seed",
        str(seed),
        "--time-to-teleport",
        f"{config.time_to_teleport_s}",
        *own_options,
        "--no-step-log",
        "true",
        "--no-warnings",
        "true",
        "--duration-log.disable",
        "true",
        "--error-log",
        str(errors_log),
        "--statistic-output",
        str(stats_file),
        *view.sumo_args,
        *extra_args,
    )
    return RunSetup(
        config=config,
        replicate=replicate,
        seed=seed,
        run_id=run_id_for("sumo", config.identity_digest(), replicate),
        scenario=scenario,
        enabled=enabled,
        trips={tr.veh_id: tr for tr in scenario.trips},
        classes=classes,
        dt_s=dt,
        record_every=round(config.record_every_s / dt) if config.record_every_s > 0 else 0,
        queue_every=round(config.queue_every_s / dt) if config.queue_every_s > 0 else 0,
        period=config.manager_period_steps,
        # approach lanes of every signal, with their edge (the queue events' detail)
        queue_lanes=sorted(
            {lane: edge_of(lane) for sig in scenario.signals for lane, _ in sig.in_lanes}.items()
        ),
        det_out=det_out,
        det_where=det_where,
        errors_log=errors_log,
        stats_file=stats_file,
        cmd=cmd,
        view=view,
    )


def start_sumo(L: Any, setup: RunSetup) -> None:
    """``L.start`` or :class:`ScenarioError` with the first line of SUMO's error log."""
    try:
        L.start(list(setup.cmd))
    except Exception as exc:  # libsumo raises TraCIException / FatalTraCIError
        errors = setup.errors_log
        lines = errors.read_text().strip().splitlines() if errors.exists() else []
        first = lines[0] if lines else (str(exc).splitlines() or [type(exc).__name__])[0]
        with contextlib.suppress(Exception):
            L.close()
        raise ScenarioError(f"SUMO cannot load the scenario: {first}") from exc
