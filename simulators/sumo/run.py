"""``simulate(config)``: run SUMO in-process through libsumo and return the event log.

Choices recorded:

- libsumo only (no TraCI sockets); one simulation per process at a time, always closed in
  ``finally``. SUMO is silenced (``--no-step-log --no-warnings --duration-log.disable``)
  and the pyarrow-version banner libsumo prints at import is swallowed.
- Temporary files (route file, detector file, detector output) live in a temporary
  directory that is deleted after the run; the only persistent file is the network cache.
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
  ``x`` is SUMO's odometer (``vehicle.getDistance``: metres driven since insertion);
  ``cf_mode`` is the SUMO vType in effect (``ordinary``, ``acc``, ``cacc`` or
  ``cacc_follower``), i.e. which parameter set drives the vehicle; ``gap`` and
  ``leader_id`` are null without a leader within ``LEADER_RANGE_M``. A step is recorded
  before the platoon manager's tick at the same step, so ``platoon_role`` is the role whose
  parameters were in force during that step (and agrees with ``cf_mode``).
- ``vtype`` is the vehicle's class from its assignment (ordinary/acc/cacc), never the SUMO
  type id, which changes for platoon followers.
- events: ``depart`` (source = first edge, detail ``route=A;class=acc;scheduled_s=12.3``:
  the insertion delay is ``t - scheduled_s``), ``arrive`` (source = last edge, detail
  ``route=A;class=acc``), ``detector`` (an instant induction loop 0.5 m before the stop
  line of every lane entering a signal; t is SUMO's entry time, source the detector id,
  detail ``tls=J2;edge=m1;lane=m1_0``), ``signal`` (each phase change, source = tls,
  detail ``phase=0;state=GGrr;in=cJ2n_in,cJ2s_in,m1;links=m1,m1,cJ2n_in,cJ2s_in``: ``in``
  lists the approach edges, ``links`` the approach edge of each character of the state;
  the phase in force at t=0 is logged at 0),
  ``teleport`` (start of a teleport), ``collision`` (source = lane, veh = collider, detail
  ``victim=...;type=...``) and the platoon events of :mod:`simulators.sumo.manager`.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import tempfile
import threading
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pyarrow as pa

from simulators.common import run_id_for
from simulators.schema import SIM_RUNS_SCHEMA, SimulationResult, events_schema, steps_schema
from simulators.sumo.arterial import Trip
from simulators.sumo.config import SumoConfig
from simulators.sumo.errors import ScenarioError
from simulators.sumo.manager import PlatoonManager, VehState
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
    return "\n".join(
        f'  <vType id="{vid}" {common} tau="{p.tau_s}" minGap="{p.min_gap_m}"'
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


class _Log:
    """Column buffers for the events table."""

    def __init__(self) -> None:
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
    ) -> None:
        c = self.cols
        c["t"].append(t)
        c["kind"].append(kind)
        c["source"].append(source)
        c["veh_id"].append(veh)
        c["vtype"].append(vtype)
        c["v"].append(v)
        c["gap"].append(gap)
        c["detail"].append(detail)


def _dict_array(values: list[Any], typ: pa.DataType) -> pa.Array:
    arr = pa.array(values, pa.string()).dictionary_encode()
    try:
        return arr.cast(typ)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        return arr  # more distinct values than the schema's int8 index holds (int32 index)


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


def _run_one(
    config: SumoConfig, replicate: int, extra_args: tuple[str, ...] = ()
) -> tuple[dict[str, Any], pa.Table, pa.Table]:
    """One run; ``extra_args`` (extra SUMO options) is for the benchmark only."""
    seed = config.seed + replicate
    scenario = build_scenario(config, seed)
    links = scenario.platoon_edges(config.platoon_links)  # validated for every kind
    # No manager at all for ACC runs and for platoon_links "none" (the bare run).
    enabled = links if config.kind == "cacc" and links else None
    trips = {tr.veh_id: tr for tr in scenario.trips}
    classes = vehicle_classes(scenario.trips, seed, config.share, config.kind)
    run_id = run_id_for("sumo", config.identity_digest(), replicate)
    log = _Log()
    steps: dict[str, list[Any]] = {
        k: []
        for k in (
            "t",
            "veh_id",
            "vtype",
            "edge",
            "lane",
            "x",
            "v",
            "a",
            "gap",
            "leader_id",
            "cf_mode",
            "platoon_id",
            "platoon_role",
        )
    }
    L = _libsumo()
    tc = _constants()
    dt = config.step_length_s
    record_every = round(config.record_every_s / dt) if config.record_every_s > 0 else 0
    period = config.manager_period_steps
    with tempfile.TemporaryDirectory(prefix="acclab-sumo-") as tmp:
        tmp_dir = Path(tmp)
        routes = tmp_dir / "routes.rou.xml"
        routes.write_text(_route_xml(config, scenario.trips, classes))
        det_out = tmp_dir / "detectors.out.xml"
        det_xml, det_where = _detector_xml(scenario, det_out)
        add = tmp_dir / "detectors.add.xml"
        add.write_text(det_xml)
        cmd = [
            "sumo",
            "-n",
            str(scenario.net_file),
            "-r",
            str(routes),
            "-a",
            ",".join([str(add), *(str(f) for f in scenario.additional_files)]),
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
            str(tmp_dir / "errors.log"),
            *extra_args,
        ]
        full = record_every > 0
        watch = full or enabled is not None
        var_ids = [
            tc.VAR_ROAD_ID,
            tc.VAR_LANE_ID,
            tc.VAR_SPEED,
            tc.VAR_ACCELERATION,
            tc.VAR_LEADER,
            tc.VAR_ROUTE_INDEX,
        ]
        if full:
            var_ids += [tc.VAR_DISTANCE, tc.VAR_TYPE]
        leader_param = {tc.VAR_LEADER: LEADER_RANGE_M}
        with _LOCK:
            try:
                L.start(cmd)
            except Exception as exc:  # libsumo raises TraCIException / FatalTraCIError
                errors = tmp_dir / "errors.log"
                lines = errors.read_text().strip().splitlines() if errors.exists() else []
                first = lines[0] if lines else (str(exc).splitlines() or [type(exc).__name__])[0]
                with contextlib.suppress(Exception):
                    L.close()
                raise ScenarioError(f"SUMO cannot load the scenario: {first}") from exc
            try:
                manager = None
                if enabled is not None:
                    manager = PlatoonManager(
                        L,
                        enabled,
                        config.join_range_m,
                        config.relay_braking_m_s2,
                        period * dt,
                        lambda t, k, s, v, sp, g, d: log.add(
                            t, k, s, v, classes.get(v) if v else None, sp, g, d
                        ),
                        relay_max_m_s2=config.decel_m_s2,
                    )
                tls_next: dict[str, float] = {}
                tls_state: dict[str, tuple[int, str]] = {}
                tls_in = {
                    sig.tls_id: f"in={','.join(sig.in_edges)};links={','.join(sig.link_edges)}"
                    for sig in scenario.signals
                }
                for tls in sorted(tls_in):
                    _signal_event(L, log, 0.0, tls, tls_in[tls], tls_state)
                    tls_next[tls] = L.trafficlight.getNextSwitch(tls)
                next_switch = min(tls_next.values(), default=float("inf"))
                watched: dict[str, None] = {}  # insertion-ordered set (getters reader)
                enabled_edges = sorted(enabled) if enabled is not None else []
                step = 0
                end_t = 0.0
                end_demand = max((tr.depart_s for tr in scenario.trips), default=0.0)
                while True:
                    L.simulationStep()
                    step += 1
                    t = round(step * dt, 6)
                    for v in L.simulation.getDepartedIDList():
                        tr = trips[v]
                        cls = classes[v]
                        log.add(
                            t,
                            "depart",
                            tr.edges[0],
                            v,
                            cls,
                            L.vehicle.getSpeed(v),
                            None,
                            f"route={tr.route};class={cls};scheduled_s={tr.depart_s:.2f}",
                        )
                        if READER == "subscriptions" and (full or (watch and cls == "cacc")):
                            L.vehicle.subscribe(v, var_ids, 0, 2**31 - 1, leader_param)
                        elif full:
                            watched[v] = None
                        if manager is not None and cls == "cacc":
                            manager.add(v)
                    for v in L.simulation.getArrivedIDList():
                        watched.pop(v, None)
                        tr = trips[v]
                        log.add(
                            t,
                            "arrive",
                            tr.edges[-1],
                            v,
                            classes[v],
                            None,
                            None,
                            f"route={tr.route};class={classes[v]}",
                        )
                        if manager is not None and classes[v] == "cacc":
                            manager.remove(t, v, "arrived")
                    for v in L.simulation.getStartingTeleportIDList():
                        log.add(t, "teleport", None, v, classes[v], None, None, "start")
                        if manager is not None and classes[v] == "cacc":
                            manager.remove(t, v, "teleport")
                    for c in L.simulation.getCollisions():
                        log.add(
                            t,
                            "collision",
                            c.lane,
                            c.collider,
                            classes.get(c.collider),
                            c.colliderSpeed,
                            None,
                            f"victim={c.victim};type={c.type}",
                        )
                    if t + 1e-9 >= next_switch:
                        for tls, ts in tls_next.items():
                            if t + 1e-9 >= ts:
                                _signal_event(L, log, t, tls, tls_in[tls], tls_state)
                                tls_next[tls] = L.trafficlight.getNextSwitch(tls)
                        next_switch = min(tls_next.values())
                    tick = manager is not None and step % period == 0
                    rec = record_every > 0 and step % record_every == 0
                    if tick or rec:
                        if READER == "subscriptions":
                            res = L.vehicle.getAllSubscriptionResults()
                        elif rec:
                            res = _fetch(L, tc, watched, full)
                        else:  # manager only: CACC vehicles on the enabled edges and members
                            assert manager is not None
                            res = _fetch_for_manager(L, tc, manager, enabled_edges, classes)
                        if rec:  # before the tick: roles as in force during this step
                            _record(steps, t, res, classes, manager, tc)
                        if tick:
                            assert manager is not None
                            manager.tick(t, _states(res, classes, trips, tc))
                    end_t = t
                    if t >= config.max_time_s - 1e-9:
                        break
                    if t >= end_demand and L.simulation.getMinExpectedNumber() == 0:
                        break
            finally:
                L.close()
        if det_out.exists():
            _detector_events(log, det_out, det_where, classes)
    run = {
        "run_id": run_id,
        "simulator": "sumo",
        "scenario": scenario.name,
        "experiment": "arterial",
        "model": config.car_follow_model,
        "a_max": config.accel_m_s2,
        "kind": config.kind,
        "share": config.share,
        "placement": "uniform_draw",
        "pattern": None,
        "seed": seed,
        "replicate": replicate,
        "dt_s": dt,
        "duration_s": end_t,  # simulated time until empty (or max_time_s); demand hour in config
        "count_window_start_s": None,
        "count_window_s": None,
        "config_json": config.canonical_json(),
    }
    ev_schema = events_schema(pa.string())
    order = sorted(range(len(log.cols["t"])), key=lambda i: (log.cols["t"][i], i))
    ev_cols = {k: [v[i] for i in order] for k, v in log.cols.items()}
    return run, _table(steps, steps_schema(pa.string()), run_id), _table(ev_cols, ev_schema, run_id)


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
) -> None:
    ids = sorted(res)
    rows = [res[v] for v in ids]
    leaders = [r[tc.VAR_LEADER] for r in rows]
    steps["t"].extend([t] * len(ids))
    steps["veh_id"].extend(ids)
    steps["vtype"].extend([classes[v] for v in ids])
    for col, key in (
        ("edge", tc.VAR_ROAD_ID),
        ("lane", tc.VAR_LANE_ID),
        ("x", tc.VAR_DISTANCE),
        ("v", tc.VAR_SPEED),
        ("a", tc.VAR_ACCELERATION),
        ("cf_mode", tc.VAR_TYPE),
    ):
        steps[col].extend([r[key] for r in rows])
    steps["gap"].extend([g if lead else None for lead, g in leaders])
    steps["leader_id"].extend([lead or None for lead, _ in leaders])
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
