"""The libsumo loop of one run: one handler per kind of thing a step produces.

Vehicle state is read with libsumo getters at the recorded and manager steps only
(``READER = "getters"``; ``"subscriptions"`` is the measured alternative, docs/sumo.md).
"""

from __future__ import annotations

from typing import Any

from simulators.sumo.manager import PlatoonManager, VehState
from simulators.sumo.runsetup import RunSetup
from simulators.sumo.scenario import Trip
from simulators.sumo.tables import STEP_COLUMNS, EventLog, depart_extra, record_steps
from simulators.sumo.tables import detail_value as dv

LEADER_RANGE_M = 100.0
# How vehicle state is read: "getters" (libsumo getters, only at record / manager steps) or
# "subscriptions" (libsumo vehicle subscriptions, computed by SUMO at every step). See
# docs/sumo.md for the measurement that chose the default.
READER = "getters"


class Loop:
    """The simulation loop of one run: one handler per kind of thing a step produces.

    The handlers run in a fixed order within a step (departures, arrivals, teleport starts,
    teleport ends, the manager's membership update, collisions, queue samples, signal
    changes, then reading vehicle state for the steps table and the manager's tick); the
    events table is ordered by (t, insertion order), so that order is part of the output."""

    def __init__(self, L: Any, tc: Any, setup: RunSetup, log: EventLog) -> None:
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
        # SUMO's clock at step 0: event times are seconds after it (0 but for a .sumocfg
        # with a later begin)
        self.begin_s = setup.scenario.begin_s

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

    def run(self, progress: Any = None) -> float:
        """Step SUMO until the demand is over and the network empty (or ``max_time_s``);
        returns the simulated end time. ``progress(t_s, demand period s)``, when given, is
        called every 60 simulated seconds."""
        L, s = self.L, self.s
        self.initial_signals()
        end_demand = max((tr.depart_s for tr in s.scenario.trips), default=0.0) - self.begin_s
        step = 0
        while True:
            L.simulationStep()
            step += 1
            t = round(step * s.dt_s, 6)
            if progress is not None and step % 600 == 0:
                progress(t, s.config.duration_s)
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
        length_m = L.vehicle.getLength(v)
        if tr is None:  # a vehicle SUMO created itself: what SUMO knows of it
            src = L.vehicle.getRoadID(v)
            edges = L.vehicle.getRoute(v) or (src,)
            route_id = L.vehicle.getRouteID(v)
            vtype_id = L.vehicle.getTypeID(v).split("@", 1)[0]
            detail = f"class={cls};sumo_id={dv(v)}" + depart_extra(
                vtype_id,
                L.vehicle.getVehicleClass(v),
                "" if route_id.startswith("!") else route_id,
                edges[0],
                edges[-1],
                length_m,
            )
        else:
            src = tr.edges[0]
            scheduled_s = tr.depart_s - self.begin_s
            detail = (
                f"route={tr.route};class={cls};scheduled_s={scheduled_s:.2f};sumo_id={dv(v)}"
                + depart_extra(
                    tr.vtype_id or cls, tr.vclass, tr.route_id, tr.edges[0], tr.edges[-1], length_m
                )
            )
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
            signal_event(self.L, self.log, 0.0, tls, self.tls_in[tls], self.tls_state)
            self.tls_next[tls] = self.L.trafficlight.getNextSwitch(tls) - self.begin_s
        self.next_switch = min(self.tls_next.values(), default=float("inf"))

    def poll_signals(self, t: float) -> None:
        """``signal`` events of the signals whose switch time has come."""
        for tls, ts in self.tls_next.items():
            if t + 1e-9 >= ts:
                signal_event(self.L, self.log, t, tls, self.tls_in[tls], self.tls_state)
                self.tls_next[tls] = self.L.trafficlight.getNextSwitch(tls) - self.begin_s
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
            res = fetch(self.L, self.tc, self.watched, self.full)
        else:  # manager only: CACC vehicles on the enabled edges and members
            assert manager is not None
            res = fetch_for_manager(self.L, self.tc, manager, self.enabled_edges, self.classes)
        if rec:
            record_steps(self.steps, t, res, self.classes, manager, self.tc, self.log.ids)
        if tick:
            assert manager is not None
            manager.tick(t, manager_states(res, self.classes, s.trips, self.tc))


def fetch(L: Any, tc: Any, watched: dict[str, None], full: bool) -> dict[str, dict[int, Any]]:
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


def fetch_for_manager(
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
    res = fetch(L, tc, ids, False)
    extra = {
        r[tc.VAR_LEADER][0]: None
        for r in res.values()
        if r[tc.VAR_LEADER][0]
        and classes.get(r[tc.VAR_LEADER][0]) == "cacc"
        and r[tc.VAR_LEADER][0] not in res
    }
    if extra:
        res.update(fetch(L, tc, extra, False))
    return res


def signal_event(
    L: Any, log: EventLog, t: float, tls: str, in_edges: str, last: dict[str, tuple[int, str]]
) -> None:
    """Log the signal's phase if it changed since the last event (SUMO reports the next
    switch time one step before the new phase is in force, so unchanged polls are skipped)."""
    phase = L.trafficlight.getPhase(tls)
    state = L.trafficlight.getRedYellowGreenState(tls)
    if last.get(tls) == (phase, state):
        return
    last[tls] = (phase, state)
    log.add(t, "signal", tls, None, None, None, None, f"phase={phase};state={state};{in_edges}")


def manager_states(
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
