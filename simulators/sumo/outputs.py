"""SUMO's own outputs, read after the run: its message log, its statistics and the
detector file, turned into events (teleport details, emergency braking/stops, detector
passages). The parsers are pure functions of the text."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from simulators.sumo.tables import EventLog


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


def sumo_time_s(text: str) -> float:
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
        time_s = sumo_time_s(tm.group(1))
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


def teleport_details(
    log: EventLog,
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
            parts += [f"reason={found[n].reason}", f"lane={lane}", f"edge={edge_of(lane)}"]
        else:
            parts.append("reason=unknown")
        if row in ends:
            end_t, end_lane = ends[row]
            parts += [f"end_t={end_t:g}", f"end_lane={end_lane}", f"end_edge={edge_of(end_lane)}"]
        log.cols["detail"][row] = ";".join(parts)


def edge_of(lane: str) -> str:
    """Edge of a lane id (``m1_0`` -> ``m1``, ``:J2_0_0`` -> ``:J2_0``)."""
    return lane.rsplit("_", 1)[0] if "_" in lane else lane


def emergency_events(
    log: EventLog,
    entries: list[LogEntry],
    classes: dict[str, str],
    dt_s: float,
    begin_s: float = 0.0,
) -> None:
    """``emergency_braking`` and ``emergency_stop`` events from SUMO's warnings, at the
    run's clock (SUMO's time stamp + one step)."""
    for e in entries:
        if e.kind not in ("emergency_braking", "emergency_stop"):
            continue
        values = ";".join(f"{k}={v:g}" for k, v in e.values.items())
        detail = f"because={e.reason};{values}" if e.reason else values
        t = round(e.time_s + dt_s - begin_s, 6)
        log.add(t, e.kind, e.place, e.veh, classes.get(e.veh), None, None, detail or None)


def detector_events(
    log: EventLog,
    out_file: Path,
    where: dict[str, str],
    classes: dict[str, str],
    begin_s: float = 0.0,
) -> None:
    """``detector`` events of the instant induction loops' file (t = SUMO's entry time,
    in seconds after ``begin_s``)."""
    for _, el in ET.iterparse(out_file):
        if el.tag == "instantOut" and el.get("state") == "enter":
            veh = el.get("vehID", "")
            log.add(
                _after(float(el.get("time", "0")), begin_s),
                "detector",
                el.get("id"),
                veh,
                classes.get(veh),
                float(el.get("speed", "0")),
                None,
                where.get(el.get("id", "")),
            )
        el.clear()


def _after(time_s: float, begin_s: float) -> float:
    """SUMO's clock as seconds after ``begin_s`` (unchanged when the run begins at 0)."""
    return round(time_s - begin_s, 6) if begin_s else time_s
