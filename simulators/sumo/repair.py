"""Repaired variant of the authors' North Bethesda network, built at run time.

``repair_network(scenario_dir, cache_dir)`` reads the authors' ``*.net.xml`` (never modified,
never copied into the repository), writes a small plain-XML overlay derived from it, and
lets ``netconvert`` apply the overlay (SUMO's documented way of patching a network:
``netconvert --sumo-net-file A.net.xml -n ... -e ... -x ... -i ... -o B.net.xml``). The
result is cached as ``<cache_dir>/moco-repaired-<16 hex>.net.xml``, keyed by the sha256 of
the authors' network bytes, the overlay, the netconvert options, ``REPAIR_VERSION`` and the
netconvert version; the file is written to a temporary name and renamed, and netconvert's
header comment (date, paths) is replaced by a fixed one, so the same inputs give the same
bytes.

The causes removed (measured on SUMO 1.28, IDM, 0.1 s steps, seed 1, 1 h of demand, the
project's routes and options; docs/sumo.md, "North Bethesda teleports", has the measurements):

- **Towne Rd westbound approach, one shared lane** (``towne_rd_left_pocket``). Edge
  ``-50846720#0`` (30 m, 1 lane) carries 80 % of Montrose Rd's westbound traffic
  (turn ratio ``-50846720#1.35 -> -50846720#0`` = 0.8): 395 veh/h through to ``-143009954``
  (signal link 12, green 35 s of the 120 s cycle) and 89 veh/h to ``-142530979`` (link 13:
  permissive ``g`` in that phase, opposed by the 450 veh/h from ``143009954``, protected
  ``G`` only in the next 25 s phase, when link 12 is red). Both share the one lane, so a
  vehicle for link 13 at the head blocks the through vehicles for the rest of their green,
  and a through vehicle at the head blocks link 13 in its protected phase. Measured: 14-18
  vehicles leave ``-50846720#0`` per 300 s (170-220 veh/h against 484 veh/h demand); the
  queue spills back from 600 s through ``-50846720#1.35``, ``#2``, ``#3``, ``#4`` into the
  E Jefferson junction (``cluster_2511020106_49297289``) and beyond, and causes nearly all
  teleports of the authors' variant at 0 % (69: yield on ``-50846720#6.20_2`` and the
  right turn of ``243728741#3.83``, wrong lane and jam on ``243728742#0.25/0.50`` and
  ``244626184#2`` whose left turn into ``-50846720#4`` is blocked, jam along
  ``-50846720#2..#11``). Fix: ``-50846720#0`` gets a second lane; lane 0 keeps the through
  movement (link 12, to ``-143009954`` lane 1 as before), the new lane 1 takes the left
  movement (link 13, to ``-142530979`` lane 1 as before), and the one feeding lane
  ``-50846720#1.35_2`` connects to both (a 30 m left-turn pocket). 0 %: 69 -> 2 teleports.
- **Montrose Pkwy & Towne Rd, one straight lane** (``pkwy_towne_second_through``). On
  ``-50846713#1`` only lane 0 goes straight to ``-5974128`` (234 veh/h, signal link 1, green
  26 s of 150 s) and it also holds the 45 veh/h right turn; lanes 1-2 serve a 47 veh/h left
  turn. Measured with the first fix alone: 14-17 vehicles per 300 s leave lane 0, the queue
  spills back through the slip road ``142530980`` onto lane 0 of ``-50846720#1.35``, ``#2``,
  ``#3``, ``#4`` (lasting, about 20 vehicles standing on ``#2_0``), and gives 2-5 teleports
  per run (jam on ``-50846720#2_0``/``#3_0``, yield on ``142530980_0`` and on the left turn
  ``-5988429#0``; ACC 25 %: 5). Fix: lane 1 also goes straight, on the same signal link 1,
  into a second lane of the sink edge ``-5974128`` (147 m, vehicles leave the network at its
  end), so the two straight lanes do not merge inside the junction. ACC 25 %: 5 -> 1.
- **E Jefferson southbound, a lane without feed** (``ejefferson_sb_lane_feed``). The left
  turn of flow 6 (126 veh/h, ``243728742#0.50_4 -> -50846720#4``) is reached only through
  lane 2 of the 22 m ``243728742#0``, which the two-lane approach ``244626184#2`` does not
  feed (only the minor left turn of ``243728741#4`` does): every left-turner has to change
  lanes on 22-104 m of short edges in front of a signal, and stalls at the stop line of a
  straight lane when lane 4 is queued. Authors' variant: 16 wrong-lane teleports on
  ``243728742#0.50_1..3`` (plus jams behind them); with the first two fixes still 4 at once
  on ``243728742#0.50_3`` (CACC 50 %, extra links). Fix: connection ``244626184#2_1 ->
  243728742#0_2`` (a connection only, no lane added). That run: 4 -> 0.

Signal programs, link indices, speeds, edge lengths (but the widened sink's, +2.95 m) and
every other connection stay the authors'. Fixes 1-2 change the geometry, so the authors'
variant stays the default and this one is opt-in.

Choices recorded:

- netconvert 1.28 recomputes junction shapes when it re-imports the 2016-2018 network, which
  changes the length of 268 edges by up to 6 m; the overlay therefore gives every junction
  its own shape from the authors' network (``<node id shape>``), which keeps all edge lengths
  within 0.15 m of the authors' (the widened sink: +2.95 m). All ``tlLogic`` programs are
  written back verbatim so that netconvert cannot re-guess the program of a junction whose
  connections change.
- netconvert options as the rebuild in ``SOURCE.md``, without ``--no-turnarounds`` (loading
  a network keeps its connections, and the jtrrouter routes use 172 U-turns).
- netconvert 1.28 also recomputes the right-of-way tables (``<request>`` foes/response) of 21
  junctions. That rebuild alone, without the fixes, gave 40 teleports instead of 69 at 0 %
  (measured); the first fix on top of it gives 2, the first two 0.
- Tried and not kept: the second straight lane of ``-50846713#1`` into the one-lane
  ``-5974128`` (the two lanes then merge inside the junction): 2 teleports as without it, and
  twice the emergency brakings (354 against 171 at 0 %).
- No SUMO or jtrrouter option belongs to the repair (``sumo_options``/``jtrrouter_options``
  are empty): the teleport time stays the authors' 300 s. Routes should still be generated
  on the authors' network: jtrrouter draws 63 of the 4094 routes differently on any
  netconvert 1.28 rebuild (with or without the fixes, measured, seed 1), while edges and
  edge-to-edge connections are unchanged (tested), so every route built on the authors'
  network is valid on the repaired one and both variants see the same demand. All
  measurements of the repair used the authors' routes.
"""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from simulators.sumo.binaries import binary
from simulators.sumo.errors import ScenarioError, tool_error

REPAIR_VERSION = 3
NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--offset.disable-normalization",
    "true",
    "--junctions.corner-detail",
    "0",
    "--rectangular-lane-cut",
    "false",
)

# A connection: (from edge, to edge, from lane, to lane); with its signal: + (tls id, link index).
Conn = tuple[str, str, int, int]
SignalConn = tuple[str, str, int, int, str, int]


@dataclass(frozen=True)
class Fix:
    """One documented change of the authors' network (see the module docstring).

    ``lanes``: edge -> (lanes in the authors' net, lanes after the fix); ``expect``: signal
    connections that must exist unchanged in the authors' net (else the fix does not apply);
    ``delete``: connections removed; ``add``: connections added, with their signal link
    (tls id and link index of the authors' program, which is kept verbatim)."""

    name: str
    lanes: dict[str, tuple[int, int]]
    expect: tuple[SignalConn | Conn, ...]
    delete: tuple[Conn, ...]
    add: tuple[SignalConn | Conn, ...]


TOWNE_RD_LEFT_POCKET = Fix(
    name="towne_rd_left_pocket",
    lanes={"-50846720#0": (1, 2)},
    expect=(
        ("-50846720#0", "-143009954", 0, 1, "49228579", 12),
        ("-50846720#0", "-142530979", 0, 1, "49228579", 13),
    ),
    delete=(
        ("-50846720#1.35", "-50846720#0", 2, 0),
        ("-50846720#0", "-143009954", 0, 1),
        ("-50846720#0", "-142530979", 0, 1),
    ),
    add=(
        ("-50846720#1.35", "-50846720#0", 2, 0),
        ("-50846720#1.35", "-50846720#0", 2, 1),
        ("-50846720#0", "-143009954", 0, 1, "49228579", 12),
        ("-50846720#0", "-142530979", 1, 1, "49228579", 13),
    ),
)
PKWY_TOWNE_SECOND_THROUGH = Fix(
    name="pkwy_towne_second_through",
    lanes={"-5974128": (1, 2)},
    expect=(
        ("-50846713#1", "-5974128", 0, 0, "cluster_648538736_648538737", 1),
        ("-50846713#1", "50846755#3", 1, 0, "cluster_648538736_648538737", 2),
    ),
    delete=(),
    add=(("-50846713#1", "-5974128", 1, 1, "cluster_648538736_648538737", 1),),
)
EJEFFERSON_SB_LANE_FEED = Fix(
    name="ejefferson_sb_lane_feed",
    lanes={},
    expect=(("244626184#2", "243728742#0", 1, 1), ("244626184#2", "243728742#0", 0, 0)),
    delete=(),
    add=(("244626184#2", "243728742#0", 1, 2),),
)
FIXES: tuple[Fix, ...] = (
    TOWNE_RD_LEFT_POCKET,
    PKWY_TOWNE_SECOND_THROUGH,
    EJEFFERSON_SB_LANE_FEED,
)


@dataclass(frozen=True)
class RepairedNetwork:
    """The repaired network and what else belongs to the repair.

    ``sumo_options`` / ``jtrrouter_options`` are extra command-line options the repair needs
    (none for ``REPAIR_VERSION`` 3); ``fixes`` names the applied fixes; ``digest`` is the
    cache key (16 hex)."""

    net_file: Path
    sumo_options: tuple[str, ...]
    jtrrouter_options: tuple[str, ...]
    fixes: tuple[str, ...]
    digest: str


def _xml(root: ET.Element) -> str:
    ET.indent(root, space="    ")
    return ET.tostring(root, encoding="unicode") + "\n"


def _check(fix: Fix, net: ET.Element, net_file: Path) -> None:
    """Raise ScenarioError unless the net has what ``fix`` rewrites as the authors left it."""
    bad = f"repair {fix.name} does not apply to {net_file}"
    lanes = {
        e.get("id"): len(e.findall("lane"))
        for e in net.iter("edge")
        if e.get("function") != "internal"
    }
    for edge, (before, _) in fix.lanes.items():
        if lanes.get(edge) != before:
            raise ScenarioError(f"{bad}: edge {edge} has {lanes.get(edge, 0)} lanes, not {before}")
    conns = {
        (c.get("from"), c.get("to"), c.get("fromLane"), c.get("toLane")): (
            c.get("tl"),
            c.get("linkIndex"),
        )
        for c in net.iter("connection")
    }
    for conn in fix.expect:
        frm, to, fl, tl = conn[:4]
        signal = (str(conn[4]), str(conn[5])) if len(conn) == 6 else (None, None)
        if conns.get((frm, to, str(fl), str(tl))) != signal:
            raise ScenarioError(f"{bad}: connection {frm}_{fl} -> {to}_{tl} differs")
    for frm, to, fl, tl in fix.delete:
        if (frm, to, str(fl), str(tl)) not in conns:
            raise ScenarioError(f"{bad}: no connection {frm}_{fl} -> {to}_{tl}")
    deleted = {(frm, to, str(fl), str(tl)) for frm, to, fl, tl in fix.delete}
    for conn in fix.add:
        key = (conn[0], conn[1], str(conn[2]), str(conn[3]))
        if key in conns and key not in deleted:
            raise ScenarioError(f"{bad}: connection {key[0]}_{key[2]} -> {key[1]}_{key[3]} exists")


def overlay(net_file: Path, fixes: tuple[Fix, ...] = FIXES) -> dict[str, str]:
    """The plain-XML overlay (``nod``, ``edg``, ``con``, ``tll`` file texts) for ``net_file``.

    Pure function of the network bytes and ``fixes``: node shapes and every signal program
    are copied from the network itself (module docstring)."""
    try:
        net = ET.parse(net_file).getroot()
    except ET.ParseError as exc:
        raise ScenarioError(f"cannot read network {net_file}: {exc}") from exc
    for fix in fixes:
        _check(fix, net, net_file)
    nodes = ET.Element("nodes")
    for j in net.iter("junction"):
        if j.get("type") != "internal" and j.get("shape"):
            ET.SubElement(nodes, "node", {"id": j.get("id", ""), "shape": j.get("shape", "")})
    edges = ET.Element("edges")
    cons = ET.Element("connections")
    tll = ET.Element("tlLogics")
    for logic in net.iter("tlLogic"):
        copy = ET.SubElement(tll, "tlLogic", dict(logic.attrib))
        for child in logic:
            ET.SubElement(copy, child.tag, dict(child.attrib))
    for fix in fixes:
        for edge, (_, after) in fix.lanes.items():
            ET.SubElement(edges, "edge", {"id": edge, "numLanes": str(after)})
        for frm, to, fl, tl in fix.delete:
            attrs = {"from": frm, "to": to, "fromLane": str(fl), "toLane": str(tl)}
            ET.SubElement(cons, "delete", attrs)
        for conn in fix.add:
            frm, to, fl, tl = conn[:4]
            attrs = {"from": frm, "to": to, "fromLane": str(fl), "toLane": str(tl)}
            ET.SubElement(cons, "connection", attrs)
            if len(conn) == 6:
                signal = {**attrs, "tl": str(conn[4]), "linkIndex": str(conn[5])}
                ET.SubElement(tll, "connection", signal)
    return {"nod": _xml(nodes), "edg": _xml(edges), "con": _xml(cons), "tll": _xml(tll)}


def _netconvert_version() -> str:
    proc = subprocess.run(
        [binary("netconvert"), "--version"], capture_output=True, text=True, check=False
    )
    first = proc.stdout.strip().splitlines()
    return first[0] if first else "unknown"


_HEADER = re.compile(r"<!--.*?-->\s*", re.DOTALL)


def repair_network(scenario_dir: Path, cache_dir: Path) -> RepairedNetwork:
    """Build (or reuse from ``cache_dir``) the repaired network of the authors' scenario.

    ``scenario_dir`` must hold exactly one ``*.net.xml``, the authors' North Bethesda network
    (checked: the edges and signal links the fix rewrites must be as the authors left them,
    else ``ScenarioError``). Returns the cached network path and the options that belong to
    the repair. Deterministic: same network bytes, overlay, options and netconvert version
    give the same file name and bytes."""
    directory = Path(scenario_dir).expanduser()
    nets = sorted(directory.glob("*.net.xml"))
    if len(nets) != 1:
        names = ", ".join(p.name for p in nets) or "none"
        raise ScenarioError(f"scenario {directory} needs exactly one *.net.xml file, found {names}")
    net_file = nets[0]
    parts = overlay(net_file)
    h = hashlib.sha256()
    for chunk in (
        f"repair v{REPAIR_VERSION}",
        _netconvert_version(),
        " ".join(NETCONVERT_OPTIONS),
        *(parts[k] for k in ("nod", "edg", "con", "tll")),
    ):
        h.update(chunk.encode())
        h.update(b"\0")
    h.update(net_file.read_bytes())
    digest = h.hexdigest()[:16]
    cache = Path(cache_dir).expanduser()
    out = cache / f"moco-repaired-{digest}.net.xml"
    result = RepairedNetwork(out, (), (), tuple(f.name for f in FIXES), digest)
    if out.exists():
        return result
    cache.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="acclab-repair-") as tmp:
        t = Path(tmp)
        for k, text in parts.items():
            (t / f"overlay.{k}.xml").write_text(text)
        cmd = [
            binary("netconvert"),
            "--sumo-net-file",
            str(net_file.resolve()),
            "--node-files",
            "overlay.nod.xml",
            "--edge-files",
            "overlay.edg.xml",
            "--connection-files",
            "overlay.con.xml",
            "--tllogic-files",
            "overlay.tll.xml",
            "--output-file",
            "repaired.net.xml",
            *NETCONVERT_OPTIONS,
            "--no-warnings",
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=t)
        produced = t / "repaired.net.xml"
        if proc.returncode != 0 or not produced.exists():
            raise ScenarioError(f"netconvert failed: {tool_error(proc.stderr or proc.stdout)}")
        text = produced.read_text()
        decl, _, body = text.partition("\n")
        header = (
            f"<!-- acclab repair v{REPAIR_VERSION} ({', '.join(result.fixes)}) of {net_file.name}, "
            f"key {digest}; see simulators/sumo/repair.py -->\n"
        )
        text = decl + "\n\n" + header + _HEADER.sub("", body, count=1).lstrip()
        fd, part = tempfile.mkstemp(dir=cache, prefix=".moco-repaired-", suffix=".part")
        os.close(fd)
        Path(part).write_text(text)
        os.replace(part, out)
    return result
