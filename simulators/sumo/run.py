"""``simulate(config)``: run SUMO in-process through libsumo and return the event log.

The package by job: :mod:`~simulators.sumo.build` builds the scenario (one module per kind:
:mod:`~simulators.sumo.arterial`, :mod:`~simulators.sumo.directory`,
:mod:`~simulators.sumo.sumocfg`), :mod:`~simulators.sumo.render` writes acclab's vehicle
types, routes and detectors, :mod:`~simulators.sumo.runsetup` assembles SUMO's command
line, :mod:`~simulators.sumo.loop` steps libsumo (one handler per kind of event),
:mod:`~simulators.sumo.outputs` parses SUMO's own files after the run and
:mod:`~simulators.sumo.tables` builds the Arrow tables. This module runs them in order.

Choices recorded:

- libsumo only (no TraCI sockets); one simulation per process at a time, always closed in
  ``finally``. SUMO is silenced (``--no-step-log --no-warnings --duration-log.disable``)
  and the pyarrow-version banner libsumo prints at import is swallowed.
- Temporary files (route file, detector file, detector output, SUMO's warning log
  ``--error-log`` and ``--statistic-output``) live in a temporary directory that is
  deleted after the run; the only persistent file is the network cache. With
  ``--no-warnings`` SUMO still writes its warnings to the error log (not to the console):
  that log is parsed after the run (:func:`~simulators.sumo.outputs.parse_message_log`).
- ``veh_id``/``leader_id`` are int32 (:class:`~simulators.sumo.tables.VehIds`): the index in the
  scenario's trip list, vehicles SUMO creates itself numbered after them in first-seen
  order; SUMO's own id is in the ``depart`` detail (``sumo_id=main.12``), and vehicle ids
  inside details (``old=``, ``victim=``) are the numbers too.
- Replicate ``r`` runs with seed ``seed + r`` (demand and equipped draws both follow it).
- Times: ``t`` is seconds after the scenario's begin (0, but for a ``.sumocfg`` with a later
  ``begin``: the run starts there).
- Warnings (``SimulationResult.warnings``, one line each): what acclab changed in a user's
  ``.sumocfg`` scenario, with counts, and CACC runs without platoon links or with links on
  which no platoon formed (:func:`run_warnings`).
- The run lasts until the demand period is over and the network is empty, or
  ``max_time_s`` (``runs.duration_s`` is that simulated end time; the demand period is
  ``duration_s`` in ``config_json``); vehicles still in the network or waiting to enter
  then are simply without an ``arrive`` event.
- Vehicle state (road, lane, distance, speed, acceleration, vType, leader within
  ``LEADER_RANGE_M``, route index) is read with libsumo getters at the recorded and
  manager steps only (``READER = "getters"``). Measured against libsumo subscriptions
  (identical tables, but SUMO evaluates them at every step: 5x the recording cost) and
  SUMO's native FCD Parquet output (cheaper for the kinematic columns, but SUMO 1.28
  aborts when asked for the leader, and it has no platoon columns): docs/sumo.md.
  ``odometer_m`` is SUMO's odometer (``vehicle.getDistance``: metres driven since
  insertion) and ``x`` (the corridor coordinate of micro/macro) is null;
  ``cf_mode`` is the SUMO vType in effect (``ordinary``, ``acc``, ``cacc`` or
  ``cacc_follower``), i.e. which parameter set drives the vehicle; ``gap`` and
  ``leader_id`` are null without a leader within ``LEADER_RANGE_M``. A step is recorded
  before the platoon manager's tick at the same step, so ``platoon_role`` is the role whose
  parameters were in force during that step (and agrees with ``cf_mode``).
- ``vtype`` is the vehicle's class from its assignment (ordinary/acc/cacc), never the SUMO
  type id, which changes for platoon followers.
- events: ``depart`` (source = first edge, detail
  ``route=A;class=acc;scheduled_s=12.30;sumo_id=main.12;vtype_id=acc;vclass=passenger;
  route_id=;from=m0;to=a5;length_m=5``: the insertion delay is ``t - scheduled_s``; see
  :func:`~simulators.sumo.tables.depart_extra`), ``arrive`` (source = last edge, detail
  ``route=A;class=acc``), ``detector`` (an instant induction loop 0.5 m before the stop
  line of every lane entering a signal; t is SUMO's entry time, source the detector id,
  detail ``tls=J2;edge=m1;lane=m1_0``), ``signal`` (each phase change, source = tls,
  detail ``phase=0;state=GGrr;in=cJ2n_in,cJ2s_in,m1;links=m1,m1,cJ2n_in,cJ2s_in``: ``in``
  lists the approach edges, ``links`` the approach edge of each character of the state;
  the phase in force at t=0 is logged at 0),
  ``teleport`` (t = start; source = the lane it left; detail
  ``reason=jam;lane=m1_0;edge=m1`` from SUMO's warning, plus
  ``;end_t=412.3;end_lane=m2_0;end_edge=m2`` from libsumo's ending-teleport list when it
  reappeared; ``reason=unknown`` if the log had no line for it), ``collision`` (source =
  lane, veh = collider, detail ``victim=<veh_id>;type=...``), ``emergency_braking`` /
  ``emergency_stop`` (from SUMO's warnings, t = SUMO's time stamp + one step, i.e. the
  run's clock; source = lane; detail ``decel=9;wished=2;severity=1`` /
  ``because=...;decel=..;offset=..``), ``queue`` (every ``queue_every_s``, one per
  approach lane of every signal: source = lane, detail ``edge=m1;halting=3`` with SUMO's
  ``lane.getLastStepHaltingNumber``), one ``sumo_statistics`` event at the end (source
  ``statistic-output``, detail SUMO's own totals
  ``teleports=..;jam=..;yield=..;wrong_lane=..;collisions=..;emergency_stops=..;
  emergency_braking=..``) and the platoon events of :mod:`simulators.sumo.manager`.
- A CACC vehicle that starts teleporting leaves its platoon and gets its own vType back at
  once; it is managed again (standalone) when it reappears.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
import threading
from pathlib import Path
from typing import Any, NamedTuple

import pyarrow as pa

from eventlog.schema import SIM_RUNS_SCHEMA, SimulationResult, events_schema, steps_schema
from simulators.sumo.config import SumoConfig
from simulators.sumo.loop import Loop
from simulators.sumo.outputs import (
    detector_events,
    emergency_events,
    parse_message_log,
    parse_statistics,
    teleport_details,
)
from simulators.sumo.runsetup import RunSetup, build_setup, start_sumo
from simulators.sumo.tables import EventLog, VehIds, build_table

_LOCK = threading.Lock()


def _libsumo() -> Any:
    with contextlib.redirect_stdout(io.StringIO()):
        import libsumo
    return libsumo


def _constants() -> Any:
    from traci import constants

    return constants


def after_run_events(log: EventLog, setup: RunSetup, loop: Loop) -> None:
    """Events read from SUMO's files after the run: detectors, teleport details, emergency
    braking/stops, and the ``sumo_statistics`` total at the run's end time."""
    if setup.det_out.exists():
        detector_events(log, setup.det_out, setup.det_where, setup.classes, loop.begin_s)
    errors = setup.errors_log
    entries = parse_message_log(errors.read_text()) if errors.exists() else []
    teleport_details(log, entries, loop.teleport_rows, loop.teleport_end)
    emergency_events(log, entries, setup.classes, setup.dt_s, loop.begin_s)
    setup.view.finish(log.add, log.cols, setup.classes)
    if setup.stats_file.exists():
        stats = parse_statistics(setup.stats_file.read_text())
        detail = ";".join(f"{k}={v}" for k, v in stats.items())
        log.add(loop.end_t, "sumo_statistics", "statistic-output", None, None, None, None, detail)


def runs_row(setup: RunSetup, end_t: float) -> dict[str, Any]:
    """The run's row of the runs table."""
    config = setup.config
    return {
        "run_id": setup.run_id,
        "simulator": "sumo",
        "scenario": setup.scenario.name,
        "experiment": "arterial",
        "model": (
            config.car_follow_model
            if config.equipped_model == "paper_idm"
            else f"{config.car_follow_model}+ACC/CACC"
        ),
        "a_max": config.accel_m_s2,
        "kind": config.kind,
        "share": config.share,
        "placement": "uniform_draw",
        "pattern": None,
        "seed": setup.seed,
        "replicate": setup.replicate,
        "dt_s": setup.dt_s,
        "duration_s": end_t,  # simulated time until empty (or max_time_s); demand hour in config
        "count_window_start_s": None,
        "count_window_s": None,
        "config_json": config.canonical_json(),
    }


class RunOutput(NamedTuple):
    """One run: its runs row, steps and events tables, and its warnings (one line each)."""

    row: dict[str, Any]
    steps: pa.Table
    events: pa.Table
    warnings: list[str]


def run_warnings(setup: RunSetup, log: EventLog) -> list[str]:
    """What the run changed against a user's scenario (one line, with counts), and one line
    when CACC vehicles ran where no platoon formed."""
    config, scenario = setup.config, setup.scenario
    out = []
    changes = list(scenario.changes)
    n_equipped = sum(1 for c in setup.classes.values() if c != "ordinary")
    if scenario.routes_xml is not None:
        eligible = sum(1 for tr in scenario.trips if tr.equippable)
        model = (
            "the paper's parameters"
            if config.equipped_model == "paper_idm"
            else "SUMO's ACC/CACC models"
        )
        classes = ",".join(config.equipped_vclasses)
        if config.share > 0:
            changes.append(
                f"{n_equipped} of {eligible} vehicle(s) of vClass {classes} run as "
                f"{config.kind.upper()} ({model}); the other {len(scenario.trips) - n_equipped} "
                "keep the scenario's vTypes"
            )
    if changes:
        out.append(f"scenario {scenario.name} changed by acclab: " + "; ".join(changes))
    if config.kind == "cacc" and n_equipped > 0:
        if setup.enabled is None:
            out.append(
                f"{n_equipped} CACC vehicle(s) but no platoon links (platoon_links "
                f"{config.platoon_links!r}): no platoon can form; set platoon_links to edge ids"
            )
        else:
            formed = {
                part.removeprefix("edge=")
                for kind, detail in zip(log.cols["kind"], log.cols["detail"], strict=True)
                if kind == "platoon_join" and detail and "role=follower" in detail
                for part in detail.split(";")
                if part.startswith("edge=")
            }
            idle = sorted(set(setup.enabled) - formed)
            if idle:
                which = "any of the" if len(idle) == len(setup.enabled) else f"{len(idle)} of the"
                out.append(
                    f"no CACC platoon formed on {which} {len(setup.enabled)} platoon link(s): "
                    + ", ".join(idle)
                )
    return out


def run_one(config: SumoConfig, replicate: int, extra_args: tuple[str, ...] = ()) -> RunOutput:
    """One run; ``extra_args`` (extra SUMO options) is for the benchmark only."""
    L = _libsumo()
    tc = _constants()
    with tempfile.TemporaryDirectory(prefix="acclab-sumo-") as tmp:
        setup = build_setup(config, replicate, Path(tmp), extra_args)
        log = EventLog(VehIds(setup.scenario.trips))
        with _LOCK:
            start_sumo(L, setup)
            try:
                setup.view.start(L, log.add)
                loop = Loop(L, tc, setup, log)
                loop.run(PROGRESS)
            finally:
                L.close()
        after_run_events(log, setup, loop)
    order = sorted(range(len(log.cols["t"])), key=lambda i: (log.cols["t"][i], i))
    ev_cols = {k: [v[i] for i in order] for k, v in log.cols.items()}
    run_id = setup.run_id
    steps = build_table(loop.steps, steps_schema(), run_id)
    events = build_table(ev_cols, events_schema(), run_id)
    return RunOutput(runs_row(setup, loop.end_t), steps, events, run_warnings(setup, log))


# An optional observer of the simulated time: (t_s, demand period s), every 60 simulated
# seconds. It sees the run, it cannot change it (the CLI draws a progress bar with it).
PROGRESS: Any = None


def simulate(config: SumoConfig) -> SimulationResult:
    """Run ``config.replicates`` SUMO runs and return their runs, steps and events tables."""
    runs, steps, events, warnings = [], [], [], []
    for r in range(config.replicates):
        run, st, ev, found = run_one(config, r)
        runs.append(run)
        steps.append(st)
        events.append(ev)
        warnings += [w for w in found if w not in warnings]
    runs_tbl = pa.Table.from_pylist(runs, schema=SIM_RUNS_SCHEMA)
    return SimulationResult(
        runs=runs_tbl,
        steps=pa.concat_tables(steps, promote_options="permissive"),
        events=pa.concat_tables(events, promote_options="permissive"),
        warnings=tuple(warnings),
    )
