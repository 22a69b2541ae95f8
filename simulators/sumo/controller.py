"""The controller view of a SUMO run: signal groups, phase events, detectors, edge exits.

What a field signal controller logs (phases per signal group, detector on/off) derived from
a SUMO run at almost no cost per step: the detectors are SUMO ``instantInductionLoop``\\ s
whose output file is parsed after the run, the phase events come from the ``signal``
events the run already logs, and the edge exits from SUMO's vehroute output. Every function
here is pure (text, tuples and lists in, rows out); :mod:`simulators.sumo.run` calls them.

**Signal groups (phases).** A signal group of a traffic light is a set of link indices
(positions of its state string) whose states are identical in every phase of the program in
force at the run's start (``trafficlight.getProgram``). Groups that are green in no phase
(never served) or in every phase (never stopped) are not phases and get no events. Groups
are numbered 1, 2, ... in order of their first green in the program (the index of the first
SUMO phase that gives them G or g), ties by their lowest link index. NEMA numbers (2/6 main
through, 4/8 cross through, odd numbers for the protected lefts) are not attempted: SUMO's
program does not say which approach is the main street nor the ring structure, so a number
is an index, not a NEMA movement.

**States.** A group's state is the state of its first link: ``G``, ``g``, ``O`` (off, no
signal: the vehicles have priority) -> green, ``y``, ``Y``, ``o`` -> yellow, anything else
(``r``, ``R``, ``s``, ``u``) -> red. ``red_clearance`` is the red after a yellow; it lasts
until another group of the same device turns green (then ``red``: the end of the red
clearance). A green -> red without yellow is ``red`` directly. At the run's start every
group gets its current state (a group red at t = 0 is ``red``). Within one time stamp the
events are written in Indiana order: phase ends, yellows and reds first, then the ends of
red clearance, then the greens.

**Phase ends** (``phase_end``, actuated programs only: SUMO types ``actuated`` and
``delay_based``). When a group's green ends at the end of a SUMO phase with
``minDur < maxDur``, the reason is ``max_out`` if that phase lasted ``maxDur`` (to within
half a step), else ``gap_out`` (SUMO ended it early: the gap at its detectors exceeded
``max-gap`` after ``minDur``). A green that ends at the end of a fixed phase
(``minDur == maxDur``, and every phase of a fixed-time program) has no recorded reason: no
actuation decided it, so ``force_off`` (the coordinator's end of an actuated green) is never
written.

**Detectors** (:func:`detector_specs`), on every lane entering a signal:

- ``sb_<lane>``, function ``stop_bar_presence``: a zone of ``stop_bar_length_m`` whose
  downstream end is ``stop_bar_setback_m`` before the stop line (the stop-bar count loop's
  place); ``detector_on`` when a vehicle's front passes the zone's upstream end,
  ``detector_off`` when its rear passes the downstream end, so a vehicle occupies it for
  (vehicle length + zone length) / speed. Two instant loops mark the ends: ``<id>_up`` and
  the stop-bar count loop ``e1_<lane>`` itself (its leave times; one loop less under the
  standing queue, where an instant loop writes a line per step). A zone longer than its
  lane starts at the lane's start (``distance_m`` is
  the zone's downstream end either way).
- ``adv_<lane>``, function ``advance_count``: one instant loop ``advance_setback_m`` before
  the stop line; on/off = front/rear passing it. On a lane shorter than the setback the loop
  is at the lane's start, and ``distance_m`` is that (shorter) distance: the detector is
  never moved onto upstream lanes, which may be several, or junction-internal.
- ``e1_<lane>``, function ``stop_bar_count``: the run's existing stop-bar crossing loop
  (``detector`` events); listed in ``detector_config`` only.

A detector's phase is the group that has the most links from its lane (ties: the lowest
number; a lane whose links are in no group gets phase 0). Channels are numbered per device
from 1: presence detectors, then advance, then count detectors, each by lane id.

On/off pairing: a vehicle's ``on`` is matched with its next ``off`` on the same detector, so
the presence zone reports every vehicle its stop-bar count loop counts. A vehicle that
changes lanes into a zone is on from the moment its front passes the zone's downstream end
(an occupancy shorter than the true one, by the time it spent in the zone before); one that
changes lanes out of a zone, or is still on a detector when the run ends, is not reported
by that detector.

**Edge exits** (:func:`parse_vehroute`): SUMO's ``--vehroute-output`` with
``--vehroute-output.exit-times`` and ``--vehroute-output.last-route`` (a rerouted vehicle's
final route): one row per vehicle and edge of its route, at SUMO's exit time. Vehicles that
have not arrived when the run ends are not in SUMO's file (no rows).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

GREEN, YELLOW, RED_CLEARANCE, RED = "green", "yellow", "red_clearance", "red"
ACTUATED_TYPES = ("actuated", "delay_based")
STOP_BAR_PRESENCE, ADVANCE_COUNT, STOP_BAR_COUNT = (
    "stop_bar_presence",
    "advance_count",
    "stop_bar_count",
)
COUNT_PREFIX = "e1_"  # the run's stop-bar count loops (simulators.sumo.render)
_FUNCTION_ORDER = {STOP_BAR_PRESENCE: 0, ADVANCE_COUNT: 1, STOP_BAR_COUNT: 2}


def encode(value: object) -> str:
    """A ``detail`` value with ``%``, ``;``, ``=`` and ``,`` percent-encoded."""
    s = str(value)
    for ch, code in (("%", "%25"), (";", "%3B"), ("=", "%3D"), (",", "%2C")):
        s = s.replace(ch, code)
    return s


def char_state(ch: str) -> str:
    """green, yellow or red of one character of a SUMO signal state."""
    if ch in "GgO":
        return GREEN
    if ch in "yYo":
        return YELLOW
    return RED


# -- signal groups ---------------------------------------------------------------------


@dataclass(frozen=True)
class ProgramPhase:
    """One phase of a SUMO program (``trafficlight.getAllProgramLogics``)."""

    state: str
    duration_s: float
    min_dur_s: float
    max_dur_s: float


@dataclass(frozen=True)
class SignalGroup:
    """A numbered signal group: its link indices and the incoming lanes of those links."""

    number: int
    links: tuple[int, ...]
    lanes: tuple[str, ...]


def signal_groups(
    states: Sequence[str], link_lanes: Sequence[Sequence[str]] = ()
) -> tuple[SignalGroup, ...]:
    """The signal groups of a program given its phases' state strings (module docstring).

    ``link_lanes[i]`` are the incoming lanes of link index ``i`` (libsumo's
    ``getControlledLinks``); missing entries give no lanes."""
    if not states:
        return ()
    n = min(len(s) for s in states)
    columns: dict[tuple[str, ...], list[int]] = {}
    for i in range(n):
        columns.setdefault(tuple(s[i] for s in states), []).append(i)
    found = []
    for column, links in columns.items():
        greens = [k for k, ch in enumerate(column) if char_state(ch) == GREEN]
        if not greens or len(greens) == len(column):
            continue
        found.append((greens[0], links[0], tuple(links)))
    found.sort()
    out = []
    for number, (_, _, links) in enumerate(found, start=1):
        lanes = sorted({ln for i in links if i < len(link_lanes) for ln in link_lanes[i]})
        out.append(SignalGroup(number, links, tuple(lanes)))
    return tuple(out)


def phase_config_detail(group: SignalGroup) -> str:
    """``phase_config`` detail: ``phase=1;links=0,1;lanes=m1_0,m1_1``."""
    links = ",".join(str(i) for i in group.links)
    lanes = ",".join(encode(ln) for ln in group.lanes)
    return f"phase={group.number};links={links};lanes={lanes}"


def lane_phase(
    lane: str, groups: Sequence[SignalGroup], link_lanes: Sequence[Sequence[str]]
) -> int:
    """The phase of a detector on ``lane``: the group with most links from it (ties: lowest
    number), 0 when none."""
    best = (0, 0)  # (links from the lane, -number)
    number = 0
    for g in groups:
        k = sum(1 for i in g.links if i < len(link_lanes) and lane in link_lanes[i])
        if k and (k, -g.number) > best:
            best, number = (k, -g.number), g.number
    return number


# -- phase events from the signal state sequence ------------------------------------------


@dataclass(frozen=True)
class SignalChange:
    """One logged signal change of a device: time, SUMO phase index, state string."""

    t: float
    phase_index: int
    state: str


@dataclass(frozen=True)
class PhaseEvent:
    """One controller event of a device: ``kind`` is ``phase`` or ``phase_end``; ``value`` is
    the state (phase) or the reason (phase_end)."""

    t: float
    kind: str
    phase: int
    value: str

    def detail(self) -> str:
        key = "state" if self.kind == "phase" else "reason"
        return f"phase={self.phase};{key}={self.value}"


def phase_events(
    changes: Sequence[SignalChange],
    groups: Sequence[SignalGroup],
    program: Sequence[ProgramPhase] = (),
    actuated: bool = False,
    half_step_s: float = 0.05,
) -> list[PhaseEvent]:
    """``phase`` (and, for an actuated program, ``phase_end``) events of one device from its
    sequence of signal changes (the first one is the state at the run's start)."""
    out: list[PhaseEvent] = []
    current: dict[int, str] = {}
    for k, ch in enumerate(changes):
        ends: list[PhaseEvent] = []
        stops: list[PhaseEvent] = []
        clear_ends: list[PhaseEvent] = []
        greens: list[PhaseEvent] = []
        new: dict[int, str] = {}
        for g in groups:
            raw = char_state(ch.state[g.links[0]]) if g.links[0] < len(ch.state) else RED
            old = current.get(g.number)
            if raw == RED and old in (YELLOW, RED_CLEARANCE):
                raw = RED_CLEARANCE
            new[g.number] = raw
            if raw == old:
                continue
            ev = PhaseEvent(ch.t, "phase", g.number, raw)
            (greens if raw == GREEN else stops).append(ev)
            if old == GREEN and k > 0 and actuated:
                reason = _end_reason(changes[k - 1], ch.t, program, half_step_s)
                if reason:
                    ends.append(PhaseEvent(ch.t, "phase_end", g.number, reason))
        if greens:
            turned = {e.phase for e in greens}
            for g in groups:
                if g.number not in turned and new[g.number] == RED_CLEARANCE:
                    new[g.number] = RED
                    clear_ends.append(PhaseEvent(ch.t, "phase", g.number, RED))
        out += ends + sorted(stops, key=lambda e: e.phase) + clear_ends + greens
        current = new
    return out


def _end_reason(
    start: SignalChange, end_t: float, program: Sequence[ProgramPhase], half_step_s: float
) -> str | None:
    """gap_out / max_out of the SUMO phase that began at ``start`` and ended at ``end_t``,
    or None when it is not actuated (minDur == maxDur) or unknown."""
    if not 0 <= start.phase_index < len(program):
        return None
    ph = program[start.phase_index]
    if ph.min_dur_s >= ph.max_dur_s:
        return None
    return "max_out" if end_t - start.t >= ph.max_dur_s - half_step_s else "gap_out"


# -- detectors ---------------------------------------------------------------------------


@dataclass(frozen=True)
class DetectorSpec:
    """One logical detector: id, device, lane, function, distance of its downstream end from
    the stop line, and the instant loops (id, position from the lane's start) that mark it.
    ``loops`` is (on loop, off loop); both the same for a point detector; empty for the
    stop-bar count detector (an existing loop)."""

    det_id: str
    device: str
    lane: str
    function: str
    distance_m: float
    loops: tuple[tuple[str, float], ...]


def detector_specs(
    signals: Iterable[tuple[str, Sequence[tuple[str, float]]]],
    advance_setback_m: float,
    stop_bar_length_m: float,
    stop_bar_setback_m: float,
) -> list[DetectorSpec]:
    """Presence, advance and count detectors on every lane entering a signal, per device in
    channel order (module docstring). ``signals`` is (tls id, [(lane, length m)])."""
    out = []
    for tls, lanes in signals:
        pres, adv, cnt = [], [], []
        for lane, length_m in sorted(lanes):
            dn = max(0.0, length_m - stop_bar_setback_m)
            up = max(0.0, dn - stop_bar_length_m)
            sb = f"sb_{lane}"
            pres.append(
                DetectorSpec(
                    sb,
                    tls,
                    lane,
                    STOP_BAR_PRESENCE,
                    round(length_m - dn, 3),
                    ((f"{sb}_up", up), (f"{COUNT_PREFIX}{lane}", dn)),
                )
            )
            pos = max(0.0, length_m - advance_setback_m)
            ad = f"adv_{lane}"
            adv.append(
                DetectorSpec(
                    ad, tls, lane, ADVANCE_COUNT, round(length_m - pos, 3), ((ad, pos),) * 2
                )
            )
            cnt.append(
                DetectorSpec(
                    f"{COUNT_PREFIX}{lane}", tls, lane, STOP_BAR_COUNT, round(length_m - dn, 3), ()
                )
            )
        out += pres + adv + cnt
    return out


def detector_xml(specs: Sequence[DetectorSpec], out_file: Path) -> str:
    """SUMO additional file with the instant loops of ``specs`` (one output file), but the
    stop-bar count loops, which the run builds itself."""
    lines = ["<additional>"]
    seen: set[str] = set()
    for d in specs:
        for loop_id, pos in d.loops:
            if loop_id in seen or loop_id.startswith(COUNT_PREFIX):
                continue
            seen.add(loop_id)
            lines.append(
                f'  <instantInductionLoop id="{loop_id}" lane="{d.lane}" pos="{pos:.2f}"'
                f' file="{out_file}" friendlyPos="true"/>'
            )
    lines.append("</additional>")
    return "\n".join(lines) + "\n"


def detector_config_detail(spec: DetectorSpec, channel: int, phase: int) -> str:
    """``detector_config`` detail (EVENTS.md's field order)."""
    return (
        f"device={encode(spec.device)};channel={channel};phase={phase};function={spec.function};"
        f"lane={encode(spec.lane)};distance_m={spec.distance_m:g}"
    )


def channels(specs: Sequence[DetectorSpec]) -> dict[str, int]:
    """Detector id -> channel number, from 1 per device in the order of ``specs``."""
    out: dict[str, int] = {}
    per_device: dict[str, int] = {}
    for d in sorted(specs, key=lambda d: (d.device, _FUNCTION_ORDER[d.function], d.lane)):
        per_device[d.device] = per_device.get(d.device, 0) + 1
        out[d.det_id] = per_device[d.device]
    return out


@dataclass(frozen=True)
class LoopPass:
    """One line of SUMO's instantInductionLoop output."""

    loop_id: str
    t: float
    state: str  # enter / leave (stay lines are dropped)
    veh: str
    speed_m_s: float


def parse_instant_loops(path: Path) -> list[LoopPass]:
    """The enter and leave lines of an instantInductionLoop output file (SUMO's XML, or its
    Parquet output for a ``.parquet`` file: one string column per attribute), in file order.
    The ``stay`` lines (one per step while a vehicle is over the loop) are dropped."""
    if path.suffix == ".parquet":
        return _parse_instant_parquet(path)
    out = []
    for _, el in ET.iterparse(path):
        if el.tag == "instantOut":
            state = el.get("state", "")
            if state in ("enter", "leave"):
                out.append(
                    LoopPass(
                        el.get("id", ""),
                        float(el.get("time", "0")),
                        state,
                        el.get("vehID", ""),
                        float(el.get("speed", "0")),
                    )
                )
        el.clear()
    return out


def _parse_instant_parquet(path: Path) -> list[LoopPass]:
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    cols = ["instantOut_" + c for c in ("id", "time", "state", "vehID", "speed")]
    table = pq.read_table(path, columns=cols)
    table = table.filter(pc.is_in(table[cols[2]], pa_strings(("enter", "leave"))))
    ids, states, vehs = (table[c].to_pylist() for c in (cols[0], cols[2], cols[3]))
    times = pc.cast(table[cols[1]], "float64").to_pylist()
    speeds = pc.cast(table[cols[4]], "float64").to_pylist()
    return [LoopPass(*row) for row in zip(ids, times, states, vehs, speeds, strict=True)]


def pa_strings(values: Sequence[str]) -> object:
    import pyarrow as pa

    return pa.array(values, pa.string())


@dataclass(frozen=True)
class Actuation:
    """One vehicle's occupation of a detector: on (front in) and off (rear out)."""

    det_id: str
    veh: str
    on_t: float
    on_speed_m_s: float
    off_t: float
    off_speed_m_s: float


def actuations(passes: Iterable[LoopPass], specs: Sequence[DetectorSpec]) -> list[Actuation]:
    """Pair each vehicle's ``enter`` at a detector's on loop with its next ``leave`` at the
    off loop (module docstring: a zone entered by a lane change is on from the front's
    passing of its downstream end; a zone left by a lane change is not reported); sorted by
    (on time, detector, vehicle)."""
    on_of: dict[str, list[str]] = {}
    off_of: dict[str, list[str]] = {}
    zones: set[str] = set()
    for d in specs:
        if d.loops:
            on_of.setdefault(d.loops[0][0], []).append(d.det_id)
            off_of.setdefault(d.loops[1][0], []).append(d.det_id)
            if d.loops[0][0] != d.loops[1][0]:
                zones.add(d.det_id)
    open_: dict[tuple[str, str], LoopPass] = {}
    late: dict[tuple[str, str], LoopPass] = {}  # front at a zone's downstream end
    out = []
    for p in sorted(passes, key=lambda p: p.t):
        if p.state == "enter":
            for det in on_of.get(p.loop_id, ()):
                open_[(det, p.veh)] = p  # a newer entry replaces one left sideways
            for det in off_of.get(p.loop_id, ()):
                if det in zones:
                    late[(det, p.veh)] = p
        else:
            for det in off_of.get(p.loop_id, ()):
                on = open_.pop((det, p.veh), None)
                fallback = late.pop((det, p.veh), None)
                if on is None or (fallback is not None and fallback.t < on.t):
                    on = fallback
                if on is not None and on.t <= p.t:
                    out.append(Actuation(det, p.veh, on.t, on.speed_m_s, p.t, p.speed_m_s))
    out.sort(key=lambda a: (a.on_t, a.det_id, a.veh))
    return out


# -- edge exits --------------------------------------------------------------------------


@dataclass(frozen=True)
class EdgeExit:
    """A vehicle left ``edge`` at ``t`` (SUMO's vehroute exit time)."""

    veh: str
    edge: str
    t: float


def parse_vehroute(path: Path) -> list[EdgeExit]:
    """Edge exits of every vehicle in a vehroute output written with exit times; a vehicle
    whose last route (the ``route`` element, or the last of a ``routeDistribution``) has no
    ``exitTimes`` gives none."""
    out = []
    for _, el in ET.iterparse(path):
        if el.tag != "vehicle":
            continue
        routes = list(el.iter("route"))
        if routes:
            route = routes[-1]
            edges = route.get("edges", "").split()
            times = route.get("exitTimes", "").split()
            if len(edges) == len(times):
                out += [
                    EdgeExit(el.get("id", ""), e, float(t))
                    for e, t in zip(edges, times, strict=True)
                ]
        el.clear()
    return out
