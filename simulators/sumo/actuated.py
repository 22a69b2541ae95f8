"""Actuated signals for an external scenario: the authors' table as SUMO ``actuated`` programs.

The North Bethesda directory holds ``actuated_signals_cfg.xml``: for 7 of its 10 signals, the
phases (``duration``, ``state``, ``min_green``, ``max_green``), the stop-bar induction loops
that actuate each phase, and per intersection ``offset``, ``cycletime``, ``extension`` and
``gap``. It was the input of the authors' own TraCI controller, which is not in their
repository copy, so its exact rules are unknown. ``actuated_additional`` turns the table into
SUMO's native gap-based actuated control (``<tlLogic type="actuated">``, loaded as an
additional file after the network, so it replaces the fixed-time program of the same id;
the other signals keep theirs). Choices, each a reading of the table:

- A phase with detectors and ``min_green < max_green`` is actuated: ``minDur = min_green``,
  ``maxDur = max_green``, ``duration = duration`` (the starting length). A phase without
  detectors runs its ``duration`` (``minDur = maxDur = duration``): the file's own comment
  on E Jefferson says such a phase is "nonactuated to coordinate here".
- Green is extended while the time gap between vehicles at a phase's detectors stays at or
  below SUMO's ``max-gap``. ``max_gap_from="extension"`` (default) takes the intersection's
  ``extension`` (3-6 s: the US "vehicle extension", i.e. the passage time that gaps out a
  phase with stop-bar presence detectors); ``"gap"`` takes its ``gap`` (3 s everywhere).
- The listed loops are built at their lane and position (``friendlyPos``: positions beyond a
  lane's end are moved onto it) and passed to SUMO as the custom detector of an approach
  lane (``<param key="LANE" value="LOOP"/>``): of their own lane, or, for the few loops the
  table puts on the edge before a short approach, of the approach lanes their lane feeds
  (:func:`detector_lanes`). SUMO decides which loops serve a phase from the lanes that
  phase gives green, so the table's per-phase lists are not passed as such (they list,
  e.g., upstream loops for phases whose approach lane has no green of its own). Lanes with
  green and no loop get SUMO's automatic detectors.
- ``offset`` is the program's offset; ``cycletime`` is not enforced (SUMO's actuated
  programs are not coordinated), so cycles may vary as the phases extend.
- Loop ids get the prefix ``act_`` so they cannot clash with the run's own detectors; their
  output goes nowhere (``NUL``).

Deterministic: the file is a function of the table's bytes and ``max_gap_from``, written to
``<cache_dir>/<scenario>-actuated-<16 hex>.add.xml`` through a temporary name.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from simulators.sumo.errors import ScenarioError

ACTUATED_FILE = "actuated_signals_cfg.xml"
PROGRAM_ID = "acclab-actuated"
LOOP_PREFIX = "act_"
MaxGapFrom = Literal["extension", "gap"]


@dataclass(frozen=True)
class Loop:
    """One induction loop of the table: id, lane and position from the lane's start (m)."""

    id: str
    lane: str
    pos_m: float


@dataclass(frozen=True)
class Phase:
    duration_s: float
    state: str
    min_green_s: float
    max_green_s: float
    loops: tuple[Loop, ...]


@dataclass(frozen=True)
class Intersection:
    tls_id: str
    offset_s: float
    cycle_s: float
    extension_s: float
    gap_s: float
    phases: tuple[Phase, ...]


def _float(el: ET.Element, name: str, where: str) -> float:
    raw = el.get(name)
    try:
        return float(raw)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ScenarioError(f"{where}: attribute {name}={raw!r} is not a number") from None


def read_table(path: Path) -> tuple[Intersection, ...]:
    """Parse the authors' ``actuated_signals_cfg.xml``; malformed content raises ScenarioError."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ScenarioError(f"cannot read {path.name}: {exc}") from None
    out = []
    for el in root.iter("intersection"):
        tls = el.get("id")
        if not tls:
            raise ScenarioError(f"{path.name}: an intersection without id")
        phases = []
        for i, ph in enumerate(el.iter("phase")):
            where = f"{path.name}: {tls} phase {i}"
            state = ph.get("state") or ""
            if not state or set(state) - set("GgyrRuoOs"):
                raise ScenarioError(f"{where}: bad state {state!r}")
            loops = tuple(
                Loop(lp.get("id") or "", lp.get("lane") or "", _float(lp, "pos", where))
                for lp in ph.iter("inductionLoop")
            )
            if any(not lp.id or not lp.lane for lp in loops):
                raise ScenarioError(f"{where}: an inductionLoop without id or lane")
            phase = Phase(
                _float(ph, "duration", where),
                state,
                _float(ph, "min_green", where),
                _float(ph, "max_green", where),
                loops,
            )
            if not 0 < phase.min_green_s <= phase.max_green_s:
                raise ScenarioError(f"{where}: needs 0 < min_green <= max_green")
            phases.append(phase)
        if not phases:
            raise ScenarioError(f"{path.name}: intersection {tls} has no phases")
        where = f"{path.name}: {tls}"
        out.append(
            Intersection(
                tls,
                _float(el, "offset", where),
                _float(el, "cycletime", where),
                _float(el, "extension", where),
                _float(el, "gap", where),
                tuple(phases),
            )
        )
    if not out:
        raise ScenarioError(f"{path.name} has no intersections")
    return tuple(out)


def detector_lanes(table: tuple[Intersection, ...], net_file: Path) -> dict[str, dict[str, str]]:
    """Per signal, SUMO's custom-detector map: incoming lane -> loop id (with prefix).

    Checks that every signal exists with as many links as the states have. A loop on an
    incoming lane of its signal serves that lane; a loop upstream (the table has a few on
    the edge before a short approach) serves the incoming lanes its lane connects to, unless
    they have a loop of their own; a loop that reaches none raises ScenarioError."""
    import sumolib

    net = sumolib.net.readNet(str(net_file), withPrograms=True)
    tls_ids = {t.getID() for t in net.getTrafficLights()}
    out: dict[str, dict[str, str]] = {}
    for inter in table:
        if inter.tls_id not in tls_ids:
            raise ScenarioError(f"{ACTUATED_FILE}: no signal {inter.tls_id} in the network")
        links: dict[int, set[str]] = {}
        for in_lane, _out_lane, idx in net.getTLS(inter.tls_id).getConnections():
            links.setdefault(idx, set()).add(in_lane.getID())
        n_links = max(links) + 1
        incoming = set().union(*links.values())
        for i, ph in enumerate(inter.phases):
            if len(ph.state) != n_links:
                raise ScenarioError(
                    f"{ACTUATED_FILE}: {inter.tls_id} phase {i} has {len(ph.state)} signal "
                    f"states, the network's signal has {n_links} links"
                )
        loops = {lp.id: lp for ph in inter.phases for lp in ph.loops}
        lane_map: dict[str, str] = {}
        upstream: list[tuple[str, str]] = []
        for lp in sorted(loops.values(), key=lambda x: x.id):
            if lp.lane in incoming:
                lane_map.setdefault(lp.lane, LOOP_PREFIX + lp.id)
                continue
            try:
                lane = net.getLane(lp.lane)
            except KeyError:
                raise ScenarioError(f"{ACTUATED_FILE}: unknown lane {lp.lane}") from None
            fed = sorted({c.getToLane().getID() for c in lane.getOutgoing()} & incoming)
            if not fed:
                raise ScenarioError(
                    f"{ACTUATED_FILE}: loop {lp.id} on {lp.lane} reaches no approach lane "
                    f"of {inter.tls_id}"
                )
            upstream += [(to, LOOP_PREFIX + lp.id) for to in fed]
        for to, loop_id in upstream:
            lane_map.setdefault(to, loop_id)
        out[inter.tls_id] = lane_map
    return out


def render(
    table: tuple[Intersection, ...],
    lanes_by_tls: dict[str, dict[str, str]],
    max_gap_from: MaxGapFrom,
) -> str:
    """The SUMO additional file (loops, then one actuated tlLogic per intersection)."""
    loops: dict[str, Loop] = {}
    for inter in table:
        for ph in inter.phases:
            for lp in ph.loops:
                seen = loops.setdefault(lp.id, lp)
                if seen != lp:
                    raise ScenarioError(f"{ACTUATED_FILE}: loop {lp.id} listed at two places")
    lines = ["<additional>"]
    for lp in sorted(loops.values(), key=lambda x: x.id):
        lines.append(
            f'    <inductionLoop id="{LOOP_PREFIX}{lp.id}" lane="{lp.lane}" pos="{lp.pos_m:g}" '
            'period="3600" file="NUL" friendlyPos="true"/>'
        )
    for inter in table:
        gap_s = inter.extension_s if max_gap_from == "extension" else inter.gap_s
        lines.append(
            f'    <tlLogic id="{inter.tls_id}" programID="{PROGRAM_ID}" type="actuated" '
            f'offset="{inter.offset_s:g}">'
        )
        lines.append(f'        <param key="max-gap" value="{gap_s:g}"/>')
        for lane, loop_id in sorted(lanes_by_tls[inter.tls_id].items()):
            lines.append(f'        <param key="{lane}" value="{loop_id}"/>')
        for ph in inter.phases:
            actuated = bool(ph.loops) and ph.min_green_s < ph.max_green_s
            lo, hi = (ph.min_green_s, ph.max_green_s) if actuated else (ph.duration_s,) * 2
            lines.append(
                f'        <phase duration="{ph.duration_s:g}" minDur="{lo:g}" maxDur="{hi:g}" '
                f'state="{ph.state}"/>'
            )
        lines.append("    </tlLogic>")
    lines.append("</additional>")
    return "\n".join(lines) + "\n"


def actuated_additional(
    scenario_dir: Path, net_file: Path, cache_dir: Path, max_gap_from: MaxGapFrom = "extension"
) -> Path:
    """Build (or reuse) the additional file of the scenario's actuated signals; see the module
    docstring. ``net_file`` is the network the run uses (checked against the table)."""
    table_file = scenario_dir / ACTUATED_FILE
    if not table_file.is_file():
        raise ScenarioError(f"signals 'actuated' needs {ACTUATED_FILE} in {scenario_dir}")
    table = read_table(table_file)
    text = render(table, detector_lanes(table, net_file), max_gap_from)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    cache_dir.mkdir(parents=True, exist_ok=True)
    out = cache_dir / f"{scenario_dir.name}-actuated-{digest}.add.xml"
    if out.is_file() and out.read_text() == text:
        return out
    fd, tmp = tempfile.mkstemp(dir=cache_dir, prefix=".actuated-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
