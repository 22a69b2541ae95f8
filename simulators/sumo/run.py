"""``simulate(config)``: run SUMO in-process through libsumo and return the event log.

Choices recorded:

- libsumo only (no TraCI sockets); one simulation per process at a time, always closed in
  ``finally``. SUMO is silenced (``--no-step-log --no-warnings --duration-log.disable``)
  and the pyarrow-version banner libsumo prints at import is swallowed.
- Temporary files (route file, detector file, detector output, SUMO's warning log
  ``--error-log`` and ``--statistic-output``) live in a temporary directory that is
  deleted after the run; the only persistent file is the network cache. With
  ``--no-warnings`` SUMO still writes its warnings to the error log (not to the console):
  that log is parsed after the run (:func:`parse_message_log`).
- ``veh_id``/``leader_id`` are int32 (:class:`VehIds`): the vehicle's index in the
  scenario's trip list, vehicles SUMO creates itself numbered after them in first-seen
  order; SUMO's own id is in the ``depart`` detail (``sumo_id=main.12``), and vehicle ids
  inside details (``old=``, ``victim=``) are the numbers too.
- Replicate ``r`` runs with seed ``seed + r`` (demand and equipped draws both follow it).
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
  ``route=A;class=acc;scheduled_s=12.30;sumo_id=main.12``: the insertion delay is
  ``t - scheduled_s``), ``arrive`` (source = last edge, detail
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
import hashlib
import io
import re
import tempfile
import threading
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from eventlog.identity import run_id_for
from eventlog.schema import SIM_RUNS_SCHEMA, SimulationResult, events_schema, steps_schema
from simulators.sumo.arterial import Trip
from simulators.sumo.config import SumoConfig
from simulators.sumo.errors import ScenarioError
from simulators.sumo.manager import PlatoonManager, VehState
from simulators.sumo.observations import ControllerView
from simulators.sumo.scenario import Scenario, build_scenario

LEADER_RANGE_M = 100.0
# How vehicle state is read: "getters" (libsumo getters, only at record / manager steps) or
# "subscriptions" (libsumo vehicle subscriptions, computed by SUMO at every step). See
# docs/sumo.md for the measurement that chose the default.
READER = "getters"
DETECTOR_SETBACK_M = 0.5
_LOCK = threading.Lock()
_COLORS = {
    "ordinary": "0,0,255",
    "acc": "0,200,0",
    "cacc": "0,200,0",
    "cacc_follower": "255,255,255",
}


def _libsumo() -> Any:
    with contextlib.redirect_stdout(io.StringIO()):
        import libsumo
    return libsumo


def _constants() -> Any:
    from traci import constants

    return constants


def equipped_draw(seed: int, veh_id: str) -> float:
    """The vehicle's uniform draw in [0, 1): first 8 bytes of sha256("seed:veh_id")."""
    h = hashlib.sha256(f"{seed}:{veh_id}".encode()).digest()
    return int.from_bytes(h[:8], "big") / 2.0**64


def vehicle_classes(trips: Iterable[Trip], seed: int, share: float, kind: str) -> dict[str, str]:
    """Class of every vehicle: ``kind`` iff its draw is below ``share``, else ordinary."""
    return {
        tr.veh_id: (kind if equipped_draw(seed, tr.veh_id) < share else "ordinary") for tr in trips
    }


def _vtype_xml(config: SumoConfig) -> str:
    cf = config.car_follow_model
    common = (
        f'carFollowModel="{cf}" accel="{config.accel_m_s2}" decel="{config.decel_m_s2}" '
        f'length="{config.length_m}" sigma="0" speedDev="0"'
    )
    if cf == "IDM":
        common += f' delta="{config.idm_delta}"'
    else:
        # EIDM with its driver extras off: no reaction time, no estimation errors, no jerk
        # limit. tPersDrive/tPersEstimate keep their defaults: they only pace the (now zero)
        # errors, and 0 gridlocks SUMO 1.28 (measured: 236 teleports in 10 minutes).
        common += (
            f' delta="{config.idm_delta}" treaction="0" sigmaleader="0" sigmagap="0"'
            ' sigmaerror="0" jerkmax="1000" epsilonacc="0"'
        )
    params = {
        "ordinary": config.ordinary,
        "acc": config.acc,
        "cacc": config.acc,
        "cacc_follower": config.follower,
    }
    base = (
        f'accel="{config.accel_m_s2}" decel="{config.decel_m_s2}" '
        f'length="{config.length_m}" sigma="0" speedDev="0"'
    )
    attrs = dict.fromkeys(params, common)
    if config.equipped_model == "sumo_acc_cacc":
        # SUMO's field-calibrated ACC/CACC (default gains); CACC behind a non-CACC leader
        # uses its ACC law with tauCACCToACC = the ACC time gap.
        attrs["acc"] = f'carFollowModel="ACC" {base}'
        cacc = f'carFollowModel="CACC" {base} tauCACCToACC="{config.acc.tau_s}"'
        attrs["cacc"] = attrs["cacc_follower"] = cacc
    return "\n".join(
        f'  <vType id="{vid}" {attrs[vid]} tau="{p.tau_s}" minGap="{p.min_gap_m}"'
        f' color="{_COLORS[vid]}"/>'
        for vid, p in params.items()
    )


def _route_xml(config: SumoConfig, trips: Iterable[Trip], classes: dict[str, str]) -> str:
    lines = ["<routes>", _vtype_xml(config)]
    for tr in trips:
        lines.append(
            f'  <vehicle id="{tr.veh_id}" type="{classes[tr.veh_id]}" depart="{tr.depart_s:.2f}"'
            ' departLane="best" departSpeed="max">'
        )
        lines.append(f'    <route edges="{" ".join(tr.edges)}"/>')
        lines.append("  </vehicle>")
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def _detector_xml(scenario: Scenario, out_file: Path) -> tuple[str, dict[str, str]]:
    lines = ["<additional>"]
    where: dict[str, str] = {}
    for sig in scenario.signals:
        for lane, length_m in sig.in_lanes:
            det = f"e1_{lane}"
            pos = max(0.0, length_m - DETECTOR_SETBACK_M)
            lines.append(
                f'  <instantInductionLoop id="{det}" lane="{lane}" pos="{pos:.2f}"'
                f' file="{out_file}" friendlyPos="true"/>'
            )
            where[det] = f"tls={sig.tls_id};edge={lane.rsplit('_', 1)[0]};lane={lane}"
    lines.append("</additional>")
    return "\n".join(lines) + "\n", where


@dataclass(frozen=True)
class LogEntry:
    """One vehicle warning of SUMO's log. ``time_s`` is SUMO's time stamp (the start of the
    step in which it happened: the run's event time is ``time_s + step_length_s``); ``reason``
    is SUMO's wording (teleports: ``jam``, ``yield``, ``wrong lane``, ... from "waited too
    long (<reason>)", or the first words of another cause, e.g. ``collision``; emergency
    stops: the "because ..." text); ``place`` is a lane (teleport start, braking, stop) or
    an edge (teleport end); ``values`` the numbers SUMO gives (``decel``, ``wished``,
    ``severity``, ``offset``)."""

    kind: str  # teleport, teleport_end, emergency_braking, emergency_stop
    veh: str
    place: str
    time_s: float
    reason: str = ""
    values: dict[str, float] = field(default_factory=dict)


_QUOTED = re.compile(r"'([^']*)'")
_TIME = re.compile(r"time=([0-9:.]+?)\.?(?:[,\s]|$)")
_NUMBERS = re.compile(r"\b(decel|wished|severity|offset)=(-?[0-9.]+?)(?=[,)\s]|\.?$)")


def _sumo_time_s(text: str) -> float:
    """SUMO's time stamp (seconds, or h:m:s with --human-readable-time) in seconds."""
    total = 0.0
    for part in text.split(":"):
        total = total * 60 + float(part)
    return total


def parse_message_log(text: str) -> list[LogEntry]:
    """The teleport (start and end) and emergency braking/stop warnings of a SUMO log.

    Pure function of the log text (SUMO 1.28 wording); other lines are ignored:

    - ``Warning: Teleporting vehicle 'X'; waited too long (jam), lane='L', time=T.``
    - ``Warning: Teleporting vehicle 'X'; collision with vehicle 'Y', lane='L', ...``
    - ``Warning: Vehicle 'X' ends teleporting on edge 'E', time=T.``
    - ``Warning: Vehicle 'X' performs emergency braking on lane 'L' with decel=9.00,
      wished=4.50, severity=1.00, time=T.``
    - ``Warning: Vehicle 'X' performs emergency stop at the end of lane 'L' because of a
      red traffic light (decel=-14.36, offset=0.75), time=T.``
    """
    out: list[LogEntry] = []
    for line in text.splitlines():
        tm = _TIME.search(line)
        quoted = _QUOTED.findall(line)
        if tm is None or not quoted:
            continue
        time_s = _sumo_time_s(tm.group(1))
        veh = quoted[0]
        if "Teleporting vehicle '" in line:
            rest = line.split("';", 1)[1].strip() if "';" in line else ""
            why = re.match(r"waited too long \(([^)]*)\)", rest)
            reason = why.group(1) if why else re.split(r"[,']| with ", rest)[0].strip()
            lane = re.search(r"lane='([^']*)'", line)
            out.append(LogEntry("teleport", veh, lane.group(1) if lane else "", time_s, reason))
        elif "ends teleporting on edge '" in line and len(quoted) >= 2:
            out.append(LogEntry("teleport_end", veh, quoted[1], time_s))
        elif "performs emergency braking on lane '" in line and len(quoted) >= 2:
            values = {k: float(v) for k, v in _NUMBERS.findall(line)}
            out.append(LogEntry("emergency_braking", veh, quoted[1], time_s, "", values))
        elif "performs emergency stop" in line and len(quoted) >= 2:
            after = line.split(f"'{quoted[1]}'", 1)[1]
            because = after.split("(decel=", 1)[0].strip(" ,")
            values = {k: float(v) for k, v in _NUMBERS.findall(line)}
            out.append(LogEntry("emergency_stop", veh, quoted[1], time_s, because, values))
    return out


STATISTICS_KEYS = (
    ("teleports", "total", "teleports"),
    ("teleports", "jam", "jam"),
    ("teleports", "yield", "yield"),
    ("teleports", "wrongLane", "wrong_lane"),
    ("safety", "collisions", "collisions"),
    ("safety", "emergencyStops", "emergency_stops"),
    ("safety", "emergencyBraking", "emergency_braking"),
)


def parse_statistics(xml_text: str) -> dict[str, int]:
    """SUMO's ``--statistic-output``: teleports (total and by reason), collisions,
    emergency stops and emergency braking of the whole run."""
    root = ET.fromstring(xml_text)
    out = {}
    for tag, attr, key in STATISTICS_KEYS:
        el = root.find(tag)
        out[key] = int(el.get(attr, "0")) if el is not None else 0
    return out


class VehIds:
    """SUMO vehicle id -> the int32 ``veh_id`` of the tables.

    A vehicle of the scenario's trip list gets its index in that list (deterministic: the
    list is a function of the config and seed); a vehicle SUMO knows but the list does not
    (one SUMO creates itself) gets the next number in first-seen order. SUMO's own id is
    kept in the vehicle's ``depart`` event (``sumo_id=...``)."""

    def __init__(self, trips: Iterable[Trip]) -> None:
        self.index: dict[str, int] = {}
        for tr in trips:
            self.index.setdefault(tr.veh_id, len(self.index))

    def __call__(self, veh: str | None) -> int | None:
        if not veh:
            return None
        i = self.index.get(veh)
        if i is None:
            i = self.index[veh] = len(self.index)
        return i

    def label(self, veh: str) -> str:
        """The number as text, for vehicle ids inside ``detail`` strings."""
        return str(self(veh))


class _Log:
    """Column buffers for the events table (vehicle ids stored as their numbers)."""

    def __init__(self, ids: VehIds) -> None:
        self.ids = ids
        self.cols: dict[str, list[Any]] = {
            k: [] for k in ("t", "kind", "source", "veh_id", "vtype", "v", "gap", "detail")
        }

    def add(
        self,
        t: float,
        kind: str,
        source: str | None,
        veh: str | None,
        vtype: str | None,
        v: float | None,
        gap: float | None,
        detail: str | None,
    ) -> int:
        """Append one event; returns its row index (for details filled in after the run)."""
        c = self.cols
        c["t"].append(t)
        c["kind"].append(kind)
        c["source"].append(source)
        c["veh_id"].append(self.ids(veh))
        c["vtype"].append(vtype)
        c["v"].append(v)
        c["gap"].append(gap)
        c["detail"].append(detail)
        return len(c["t"]) - 1


def _dict_array(values: list[Any], typ: pa.DataType) -> pa.Array:
    """Dictionary-encode ``values`` with the schema's index type. No fallback: the int8
    columns hold a handful of values (vtype: 3 classes, platoon_role: 3 roles, cf_mode: the
    4 vType ids of acclab's route file, as a scenario's own vTypes and demand are not
    kept), edges and lanes have int32 indices; a failing cast is a bug to see, not a
    schema to change silently."""
    return pa.array(values, pa.string()).dictionary_encode().cast(typ)


def _table(cols: dict[str, list[Any]], schema: pa.Schema, run_id: str) -> pa.Table:
    n = len(next(iter(cols.values())))
    arrays = []
    fields = []
    for f in schema:
        if f.name == "run_id":
            a = pa.array([run_id] * n, pa.string())
        elif pa.types.is_dictionary(f.type):
            a = _dict_array(cols[f.name], f.type)
        else:
            a = pa.array(cols[f.name], f.type)
        arrays.append(a)
        fields.append(pa.field(f.name, a.type, nullable=f.nullable))
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


STEP_COLUMNS = (
    "t",
    "veh_id",
    "vtype",
    "edge",
    "lane",
    "x",
    "odometer_m",
    "v",
    "a",
    "gap",
    "leader_id",
    "cf_mode",
    "platoon_id",
    "platoon_role",
)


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


def _build_setup(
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
    routes.write_text(_route_xml(config, scenario.trips, classes))
    det_out = tmp_dir / "detectors.out.xml"
    det_xml, det_where = _detector_xml(scenario, det_out)
    add = tmp_dir / "detectors.add.xml"
    add.write_text(det_xml)
    errors_log = tmp_dir / "errors.log"
    stats_file = tmp_dir / "statistics.xml"
    view = ControllerView.plan(
        config, [(s.tls_id, s.in_lanes) for s in scenario.signals], tmp_dir, DETECTOR_SETBACK_M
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
        "0",
        "--end",
        f"{config.max_time_s}",
        "--seed",
        str(seed),
        "--time-to-teleport",
        f"{config.time_to_teleport_s}",
        "--ignore-junction-blocker",
        "10",
        "--lanechange.overtake-right",
        "true",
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
            {lane: _edge_of(lane) for sig in scenario.signals for lane, _ in sig.in_lanes}.items()
        ),
        det_out=det_out,
        det_where=det_where,
        errors_log=errors_log,
        stats_file=stats_file,
        cmd=cmd,
        view=view,
    )


def _start(L: Any, setup: RunSetup) -> None:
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


class _Loop:
    """The simulation loop of one run: one handler per kind of thing a step produces.

    The handlers run in a fixed order within a step (departures, arrivals, teleport starts,
    teleport ends, the manager's membership update, collisions, queue samples, signal
    changes, then reading vehicle state for the steps table and the manager's tick); the
    events table is ordered by (t, insertion order), so that order is part of the output."""

    def __init__(self, L: Any, tc: Any, setup: RunSetup, log: _Log) -> None:
        self.L, self.tc, self.s, self.log = L, tc, setup, log
        self.classes = setup.classes
        self.steps: dict[str, list[Any]] = {k: [] for k in STEP_COLUMNS}
        self.full = setup.record_every > 0
        self.watch = self.full or setup.enabled is not None
        var_ids = [
            tc.VAR_ROAD_ID,
            tc.VAR_LANE_ID,
            tc.VAR_SPEED,
            tc.VAR_ACCELERATION,
            tc.VAR_LEADER,
            tc.VAR_ROUTE_INDEX,
        ]
        if self.full:
            var_ids += [tc.VAR_DISTANCE, tc.VAR_TYPE]
        self.var_ids = var_ids
        self.leader_param = {tc.VAR_LEADER: LEADER_RANGE_M}
        self.manager = self._make_manager()
        self.changed = False  # manager membership changed this step (apply() pending)
        self.teleport_rows: list[int] = []  # event rows of teleport starts, in order
        self.teleport_open: dict[str, int] = {}  # vehicle -> its teleport's event row
        self.teleport_end: dict[int, tuple[float, str]] = {}  # row -> (t, lane)
        self.halting_of = L._libsumo.lane_getLastStepHaltingNumber
        self.tls_next: dict[str, float] = {}
        self.tls_state: dict[str, tuple[int, str]] = {}
        self.tls_in = {
            sig.tls_id: f"in={','.join(sig.in_edges)};links={','.join(sig.link_edges)}"
            for sig in setup.scenario.signals
        }
        self.next_switch = float("inf")
        self.watched: dict[str, None] = {}  # insertion-ordered set (getters reader)
        self.enabled_edges = sorted(setup.enabled) if setup.enabled is not None else []
        self.end_t = 0.0

    def _make_manager(self) -> PlatoonManager | None:
        s, log, classes = self.s, self.log, self.classes
        if s.enabled is None:
            return None
        return PlatoonManager(
            self.L,
            s.enabled,
            s.config.join_range_m,
            s.config.relay_braking_m_s2,
            s.period * s.dt_s,
            lambda t, k, src, v, sp, g, d: log.add(
                t, k, src, v, classes.get(v) if v else None, sp, g, d
            ),
            relay_max_m_s2=s.config.decel_m_s2,
            label=log.ids.label,
        )

    def run(self) -> float:
        """Step SUMO until the demand is over and the network empty (or ``max_time_s``);
        returns the simulated end time."""
        L, s = self.L, self.s
        self.initial_signals()
        end_demand = max((tr.depart_s for tr in s.scenario.trips), default=0.0)
        step = 0
        while True:
            L.simulationStep()
            step += 1
            t = round(step * s.dt_s, 6)
            if PROGRESS is not None and step % 600 == 0:
                PROGRESS(t, s.config.duration_s)
            self.step(step, t)
            self.end_t = t
            if t >= s.config.max_time_s - 1e-9:
                break
            if t >= end_demand and L.simulation.getMinExpectedNumber() == 0:
                break
        return self.end_t

    def step(self, step: int, t: float) -> None:
        """Every handler of one step, in the order the events table relies on."""
        sim = self.L.simulation
        self.changed = False
        for v in sim.getDepartedIDList():
            self.on_depart(t, v)
        for v in sim.getArrivedIDList():
            self.on_arrive(t, v)
        for v in sim.getStartingTeleportIDList():
            self.on_teleport_start(t, v)
        for v in sim.getEndingTeleportIDList():
            self.on_teleport_end(t, v)
        if self.changed:
            assert self.manager is not None
            self.manager.apply()
        for c in sim.getCollisions():
            self.on_collision(t, c)
        if self.s.queue_every and step % self.s.queue_every == 0:
            self.sample_queues(t)
        if t + 1e-9 >= self.next_switch:
            self.poll_signals(t)
        self.read_state(step, t)

    def on_depart(self, t: float, v: str) -> None:
        """``depart`` event; start watching the vehicle; hand CACC vehicles to the manager."""
        L = self.L
        tr = self.s.trips.get(v)
        cls = self.classes.setdefault(v, "ordinary")  # not in the trips: ordinary
        if tr is None:
            src, detail = L.vehicle.getRoadID(v), f"class={cls};sumo_id={v}"
        else:
            src = tr.edges[0]
            detail = f"route={tr.route};class={cls};scheduled_s={tr.depart_s:.2f};sumo_id={v}"
        self.log.add(t, "depart", src, v, cls, L.vehicle.getSpeed(v), None, detail)
        if READER == "subscriptions" and (self.full or (self.watch and cls == "cacc")):
            L.vehicle.subscribe(v, self.var_ids, 0, 2**31 - 1, self.leader_param)
        elif self.full:
            self.watched[v] = None
        if self.manager is not None and cls == "cacc":
            self.manager.add(v)

    def on_arrive(self, t: float, v: str) -> None:
        """``arrive`` event; CACC vehicles leave the manager."""
        self.watched.pop(v, None)
        tr = self.s.trips.get(v)
        cls = self.classes.get(v, "ordinary")
        src = tr.edges[-1] if tr is not None else None
        detail = f"route={tr.route};class={cls}" if tr is not None else f"class={cls}"
        self.log.add(t, "arrive", src, v, cls, None, None, detail)
        self.teleport_open.pop(v, None)
        if self.manager is not None and cls == "cacc":
            self.manager.remove(t, v, "arrived")
            self.changed = True

    def on_teleport_start(self, t: float, v: str) -> None:
        """``teleport`` event (source and detail filled from SUMO's log after the run); a
        CACC vehicle leaves its platoon."""
        cls = self.classes.get(v, "ordinary")
        row = self.log.add(t, "teleport", None, v, cls, None, None, None)
        self.teleport_rows.append(row)
        self.teleport_open[v] = row
        if self.manager is not None and cls == "cacc":
            self.manager.remove(t, v, "teleport")
            self.changed = True

    def on_teleport_end(self, t: float, v: str) -> None:
        """Note where the teleport ended; a CACC vehicle is managed again (standalone)."""
        row = self.teleport_open.pop(v, -1)
        if row >= 0:
            self.teleport_end[row] = (t, self.L.vehicle.getLaneID(v))
        if self.manager is not None and self.classes.get(v) == "cacc":
            self.manager.add(v)

    def on_collision(self, t: float, c: Any) -> None:
        """``collision`` event (source = lane, veh = collider)."""
        detail = f"victim={self.log.ids.label(c.victim)};type={c.type}"
        cls = self.classes.get(c.collider)
        self.log.add(t, "collision", c.lane, c.collider, cls, c.colliderSpeed, None, detail)

    def sample_queues(self, t: float) -> None:
        """One ``queue`` event per approach lane of every signal."""
        for lane, edge in self.s.queue_lanes:
            detail = f"edge={edge};halting={self.halting_of(lane)}"
            self.log.add(t, "queue", lane, None, None, None, None, detail)

    def initial_signals(self) -> None:
        """The phase of every signal in force at t=0, and each one's next switch time."""
        for tls in sorted(self.tls_in):
            _signal_event(self.L, self.log, 0.0, tls, self.tls_in[tls], self.tls_state)
            self.tls_next[tls] = self.L.trafficlight.getNextSwitch(tls)
        self.next_switch = min(self.tls_next.values(), default=float("inf"))

    def poll_signals(self, t: float) -> None:
        """``signal`` events of the signals whose switch time has come."""
        for tls, ts in self.tls_next.items():
            if t + 1e-9 >= ts:
                _signal_event(self.L, self.log, t, tls, self.tls_in[tls], self.tls_state)
                self.tls_next[tls] = self.L.trafficlight.getNextSwitch(tls)
        self.next_switch = min(self.tls_next.values())

    def read_state(self, step: int, t: float) -> None:
        """At recorded and manager steps: read vehicle state, record it in the steps table
        (before the tick: roles as in force during this step), then tick the manager."""
        s, manager = self.s, self.manager
        tick = manager is not None and step % s.period == 0
        rec = s.record_every > 0 and step % s.record_every == 0
        if not (tick or rec):
            return
        if READER == "subscriptions":
            res = self.L.vehicle.getAllSubscriptionResults()
        elif rec:
            res = _fetch(self.L, self.tc, self.watched, self.full)
        else:  # manager only: CACC vehicles on the enabled edges and members
            assert manager is not None
            res = _fetch_for_manager(self.L, self.tc, manager, self.enabled_edges, self.classes)
        if rec:
            _record(self.steps, t, res, self.classes, manager, self.tc, self.log.ids)
        if tick:
            assert manager is not None
            manager.tick(t, _states(res, self.classes, s.trips, self.tc))


def _after_run_events(log: _Log, setup: RunSetup, loop: _Loop) -> None:
    """Events read from SUMO's files after the run: detectors, teleport details, emergency
    braking/stops, and the ``sumo_statistics`` total at the run's end time."""
    if setup.det_out.exists():
        _detector_events(log, setup.det_out, setup.det_where, setup.classes)
    errors = setup.errors_log
    entries = parse_message_log(errors.read_text()) if errors.exists() else []
    _teleport_details(log, entries, loop.teleport_rows, loop.teleport_end)
    _emergency_events(log, entries, setup.classes, setup.dt_s)
    setup.view.finish(log.add, log.cols, setup.classes)
    if setup.stats_file.exists():
        stats = parse_statistics(setup.stats_file.read_text())
        detail = ";".join(f"{k}={v}" for k, v in stats.items())
        log.add(loop.end_t, "sumo_statistics", "statistic-output", None, None, None, None, detail)


def _runs_row(setup: RunSetup, end_t: float) -> dict[str, Any]:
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


def _run_one(
    config: SumoConfig, replicate: int, extra_args: tuple[str, ...] = ()
) -> tuple[dict[str, Any], pa.Table, pa.Table]:
    """One run; ``extra_args`` (extra SUMO options) is for the benchmark only."""
    L = _libsumo()
    tc = _constants()
    with tempfile.TemporaryDirectory(prefix="acclab-sumo-") as tmp:
        setup = _build_setup(config, replicate, Path(tmp), extra_args)
        log = _Log(VehIds(setup.scenario.trips))
        with _LOCK:
            _start(L, setup)
            try:
                setup.view.start(L, log.add)
                loop = _Loop(L, tc, setup, log)
                loop.run()
            finally:
                L.close()
        _after_run_events(log, setup, loop)
    order = sorted(range(len(log.cols["t"])), key=lambda i: (log.cols["t"][i], i))
    ev_cols = {k: [v[i] for i in order] for k, v in log.cols.items()}
    run_id = setup.run_id
    steps = _table(loop.steps, steps_schema(), run_id)
    return _runs_row(setup, loop.end_t), steps, _table(ev_cols, events_schema(), run_id)


def _fetch(L: Any, tc: Any, watched: dict[str, None], full: bool) -> dict[str, dict[int, Any]]:
    """The getters reader: the same values as the subscriptions, read only when needed.

    Calls libsumo's compiled functions directly (``libsumo._libsumo``), skipping the Python
    wrapper layer, which is about 40 % of the reading time."""
    S = L._libsumo
    road_of, lane_of, speed_of = S.vehicle_getRoadID, S.vehicle_getLaneID, S.vehicle_getSpeed
    accel_of, leader_of, index_of = (
        S.vehicle_getAcceleration,
        S.vehicle_getLeader,
        S.vehicle_getRouteIndex,
    )
    dist_of, type_of = S.vehicle_getDistance, S.vehicle_getTypeID
    k_road, k_lane, k_speed, k_acc, k_lead, k_idx, k_dist, k_type = (
        tc.VAR_ROAD_ID,
        tc.VAR_LANE_ID,
        tc.VAR_SPEED,
        tc.VAR_ACCELERATION,
        tc.VAR_LEADER,
        tc.VAR_ROUTE_INDEX,
        tc.VAR_DISTANCE,
        tc.VAR_TYPE,
    )
    out: dict[str, dict[int, Any]] = {}
    for v in watched:
        road = road_of(v)
        if road == "":
            continue  # teleporting: not on a lane, no state this step
        r = {
            k_road: road,
            k_lane: lane_of(v),
            k_speed: speed_of(v),
            k_acc: accel_of(v),
            k_lead: leader_of(v, LEADER_RANGE_M),
            k_idx: index_of(v),
        }
        if full:
            r[k_dist] = dist_of(v)
            r[k_type] = type_of(v)
        out[v] = r
    return out


def _fetch_for_manager(
    L: Any, tc: Any, manager: PlatoonManager, edges: list[str], classes: dict[str, str]
) -> dict[str, dict[int, Any]]:
    """State of the vehicles the manager can act on, and no others: CACC vehicles on the
    enabled edges, current platoon members (wherever they are), and the CACC leaders of
    those (e.g. inside a junction). Reading every CACC vehicle in the network instead cost
    ~3x more manager time (docs/sumo.md)."""
    ids: dict[str, None] = {}
    for e in edges:
        for v in L.edge.getLastStepVehicleIDs(e):
            if classes[v] == "cacc":
                ids[v] = None
    for v in manager.member_of:
        ids[v] = None
    res = _fetch(L, tc, ids, False)
    extra = {
        r[tc.VAR_LEADER][0]: None
        for r in res.values()
        if r[tc.VAR_LEADER][0]
        and classes.get(r[tc.VAR_LEADER][0]) == "cacc"
        and r[tc.VAR_LEADER][0] not in res
    }
    if extra:
        res.update(_fetch(L, tc, extra, False))
    return res


def _signal_event(
    L: Any, log: _Log, t: float, tls: str, in_edges: str, last: dict[str, tuple[int, str]]
) -> None:
    """Log the signal's phase if it changed since the last event (SUMO reports the next
    switch time one step before the new phase is in force, so unchanged polls are skipped)."""
    phase = L.trafficlight.getPhase(tls)
    state = L.trafficlight.getRedYellowGreenState(tls)
    if last.get(tls) == (phase, state):
        return
    last[tls] = (phase, state)
    log.add(t, "signal", tls, None, None, None, None, f"phase={phase};state={state};{in_edges}")


def _teleport_details(
    log: _Log,
    entries: list[LogEntry],
    rows: list[int],
    ends: dict[int, tuple[float, str]],
) -> None:
    """Fill in each teleport event from SUMO's log: source = the lane it left, detail
    ``reason=jam;lane=L;edge=E`` plus ``;end_t=..;end_lane=..;end_edge=..`` when it
    reappeared. The n-th teleport of a vehicle in the log is its n-th teleport event."""
    by_veh: dict[str, list[LogEntry]] = {}
    for e in entries:
        if e.kind == "teleport":
            by_veh.setdefault(e.veh, []).append(e)
    numbers = {i: v for v, i in log.ids.index.items()}
    seen: dict[str, int] = {}
    for row in rows:
        veh = numbers[log.cols["veh_id"][row]]
        n = seen.get(veh, 0)
        seen[veh] = n + 1
        found = by_veh.get(veh, [])
        parts = []
        if n < len(found):
            lane = found[n].place
            log.cols["source"][row] = lane
            parts += [f"reason={found[n].reason}", f"lane={lane}", f"edge={_edge_of(lane)}"]
        else:
            parts.append("reason=unknown")
        if row in ends:
            end_t, end_lane = ends[row]
            parts += [f"end_t={end_t:g}", f"end_lane={end_lane}", f"end_edge={_edge_of(end_lane)}"]
        log.cols["detail"][row] = ";".join(parts)


def _edge_of(lane: str) -> str:
    """Edge of a lane id (``m1_0`` -> ``m1``, ``:J2_0_0`` -> ``:J2_0``)."""
    return lane.rsplit("_", 1)[0] if "_" in lane else lane


def _emergency_events(
    log: _Log, entries: list[LogEntry], classes: dict[str, str], dt_s: float
) -> None:
    """``emergency_braking`` and ``emergency_stop`` events from SUMO's warnings, at the
    run's clock (SUMO's time stamp + one step)."""
    for e in entries:
        if e.kind not in ("emergency_braking", "emergency_stop"):
            continue
        values = ";".join(f"{k}={v:g}" for k, v in e.values.items())
        detail = f"because={e.reason};{values}" if e.reason else values
        t = round(e.time_s + dt_s, 6)
        log.add(t, e.kind, e.place, e.veh, classes.get(e.veh), None, None, detail or None)


def _states(
    res: dict[str, dict[int, Any]], classes: dict[str, str], trips: dict[str, Trip], tc: Any
) -> dict[str, VehState]:
    out = {}
    for v, r in res.items():
        if classes[v] != "cacc":
            continue
        lead, gap = r[tc.VAR_LEADER]
        edges = trips[v].edges
        idx = r[tc.VAR_ROUTE_INDEX]
        out[v] = VehState(
            edge=r[tc.VAR_ROAD_ID],
            lane=r[tc.VAR_LANE_ID],
            leader=lead or None,
            gap_m=gap if lead else None,
            v_m_s=r[tc.VAR_SPEED],
            a_m_s2=r[tc.VAR_ACCELERATION],
            next_edge=edges[idx + 1] if 0 <= idx < len(edges) - 1 else None,
        )
    return out


def _record(
    steps: dict[str, list[Any]],
    t: float,
    res: dict[str, dict[int, Any]],
    classes: dict[str, str],
    manager: PlatoonManager | None,
    tc: Any,
    num: VehIds,
) -> None:
    ids = sorted(res, key=num)
    rows = [res[v] for v in ids]
    leaders = [r[tc.VAR_LEADER] for r in rows]
    steps["t"].extend([t] * len(ids))
    steps["veh_id"].extend([num(v) for v in ids])
    steps["vtype"].extend([classes[v] for v in ids])
    for col, key in (
        ("edge", tc.VAR_ROAD_ID),
        ("lane", tc.VAR_LANE_ID),
        ("odometer_m", tc.VAR_DISTANCE),
        ("v", tc.VAR_SPEED),
        ("a", tc.VAR_ACCELERATION),
        ("cf_mode", tc.VAR_TYPE),
    ):
        steps[col].extend([r[key] for r in rows])
    steps["x"].extend([None] * len(ids))  # no corridor coordinate in SUMO (schema.py)
    steps["gap"].extend([g if lead else None for lead, g in leaders])
    steps["leader_id"].extend([num(lead) for lead, _ in leaders])
    if manager is None:
        steps["platoon_id"].extend([None] * len(ids))
        steps["platoon_role"].extend([None] * len(ids))
    else:
        pr = [manager.platoon_of(v) for v in ids]
        steps["platoon_id"].extend([p for p, _ in pr])
        steps["platoon_role"].extend([r for _, r in pr])


def _detector_events(
    log: _Log, out_file: Path, where: dict[str, str], classes: dict[str, str]
) -> None:
    for _, el in ET.iterparse(out_file):
        if el.tag == "instantOut" and el.get("state") == "enter":
            veh = el.get("vehID", "")
            log.add(
                float(el.get("time", "0")),
                "detector",
                el.get("id"),
                veh,
                classes.get(veh),
                float(el.get("speed", "0")),
                None,
                where.get(el.get("id", "")),
            )
        el.clear()


# An optional observer of the simulated time: (t_s, demand period s), every 60 simulated
# seconds. It sees the run, it cannot change it (the CLI draws a progress bar with it).
PROGRESS: Any = None


def simulate(config: SumoConfig) -> SimulationResult:
    """Run ``config.replicates`` SUMO runs and return their runs, steps and events tables."""
    runs, steps, events = [], [], []
    for r in range(config.replicates):
        run, st, ev = _run_one(config, r)
        runs.append(run)
        steps.append(st)
        events.append(ev)
    runs_tbl = pa.Table.from_pylist(runs, schema=SIM_RUNS_SCHEMA)
    return SimulationResult(
        runs=runs_tbl,
        steps=pa.concat_tables(steps, promote_options="permissive"),
        events=pa.concat_tables(events, promote_options="permissive"),
    )
