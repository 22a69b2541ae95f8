"""Repaired variant of the authors' North Bethesda network (issue 11), built at run time.

``repair_network(scenario_dir, cache_dir)`` reads the authors' ``*.net.xml`` (never modified,
never copied into the repository), writes a small plain-XML overlay derived from it, and
lets ``netconvert`` apply the overlay (SUMO's documented way of patching a network:
``netconvert --sumo-net-file A.net.xml -n ... -e ... -x ... -i ... -o B.net.xml``). The
result is cached as ``<cache_dir>/moco-repaired-<16 hex>.net.xml``, keyed by the sha256 of
the authors' network bytes, the overlay, the netconvert options, ``REPAIR_VERSION`` and the
netconvert version; the file is written to a temporary name and renamed, and netconvert's
header comment (date, paths) is replaced by a fixed one, so the same inputs give the same
bytes.

The cause removed (measured on SUMO 1.28, IDM, 0.1 s steps, 0 % equipped, seed 1, 1 h of
demand; the evidence is in the findings file the lead keeps, summarised here):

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
  teleports of the authors' variant (69 per hour: yield on ``-50846720#6.20_2`` and the
  right turn of ``243728741#3.83``, wrong lane and jam on ``243728742#0.25/0.50`` and
  ``244626184#2`` whose left turn into ``-50846720#4`` is blocked, jam along
  ``-50846720#2..#11``).
  The repair gives ``-50846720#0`` a second lane: lane 0 keeps the through movement (link
  12, to ``-143009954`` lane 1 as before), the new lane 1 takes the left movement (link 13,
  to ``-142530979`` lane 1 as before), and the single feeding lane ``-50846720#1.35_2``
  connects to both (a 30 m left-turn pocket). Signal program, link indices, speeds, edge
  lengths and every other connection stay the authors'. This changes the geometry, so the
  authors' variant stays the default and this one is opt-in.

Choices recorded:

- netconvert 1.28 recomputes junction shapes when it re-imports the 2016-2018 network, which
  changes the length of 268 edges by up to 6 m; the overlay therefore gives every junction
  its own shape from the authors' network (``<node id shape>``), which keeps all edge lengths
  within 0.15 m of the authors'. All ``tlLogic`` programs are written back verbatim so that
  netconvert cannot re-guess the program of a junction whose connections change.
- netconvert options as the rebuild in ``SOURCE.md``, without ``--no-turnarounds`` (loading
  a network keeps its connections, and the jtrrouter routes use 172 U-turns).
- netconvert 1.28 also recomputes the right-of-way tables (``<request>`` foes/response) of 21
  junctions. That rebuild alone, without the fix, gave 40 teleports instead of 69 (measured);
  the fix on top of it gives 2.
- Tried and not kept: a second straight lane on ``-50846713#1`` (Montrose Pkwy & Towne Rd,
  whose 26 s straight green is also short for its 234 veh/h): no fewer teleports (2 either
  way) and twice the emergency brakings (the two lanes merge into the one-lane
  ``-5974128`` inside the junction).
- No SUMO or jtrrouter option belongs to the repair (``sumo_options``/``jtrrouter_options``
  are empty): the teleport time stays the authors' 300 s. The edges and the edge-to-edge
  connections are unchanged, so jtrrouter gives the same routes on both variants.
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

from simulators.sumo.errors import ScenarioError, tool_error

REPAIR_VERSION = 1
NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--offset.disable-normalization",
    "true",
    "--junctions.corner-detail",
    "0",
    "--rectangular-lane-cut",
    "false",
)
# The one fix (see the module docstring): edge ids, lanes and signal links of the authors' net.
POCKET_EDGE = "-50846720#0"
POCKET_FEEDER = "-50846720#1.35"
POCKET_FEEDER_LANE = 2
POCKET_TLS = "49228579"
POCKET_THROUGH = ("-143009954", 1, 12)  # (to edge, to lane, link index), from pocket lane 0
POCKET_LEFT = ("-142530979", 1, 13)  # from the new pocket lane 1
FIXES = ("towne_rd_left_pocket",)


@dataclass(frozen=True)
class RepairedNetwork:
    """The repaired network and what else belongs to the repair.

    ``sumo_options`` / ``jtrrouter_options`` are extra command-line options the repair needs
    (none for ``REPAIR_VERSION`` 1); ``fixes`` names the applied fixes; ``digest`` is the
    cache key (16 hex)."""

    net_file: Path
    sumo_options: tuple[str, ...]
    jtrrouter_options: tuple[str, ...]
    fixes: tuple[str, ...]
    digest: str


def _binary(name: str) -> str:
    import sumolib

    return sumolib.checkBinary(name)


def _xml(root: ET.Element) -> str:
    ET.indent(root, space="    ")
    return ET.tostring(root, encoding="unicode") + "\n"


def _check_pocket(net: ET.Element, net_file: Path) -> None:
    """Raise ScenarioError unless the net has the authors' Towne Rd approach unchanged."""
    edges = {e.get("id"): e for e in net.iter("edge") if e.get("function") != "internal"}
    edge = edges.get(POCKET_EDGE)
    if edge is None or POCKET_FEEDER not in edges:
        raise ScenarioError(f"repair does not apply to {net_file}: no edge {POCKET_EDGE}")
    if len(edge.findall("lane")) != 1:
        raise ScenarioError(f"repair does not apply to {net_file}: {POCKET_EDGE} has not 1 lane")
    conns = {
        (c.get("from"), c.get("to"), c.get("fromLane"), c.get("toLane")): c
        for c in net.iter("connection")
    }
    need = [
        (POCKET_FEEDER, POCKET_EDGE, str(POCKET_FEEDER_LANE), "0", None),
        (POCKET_EDGE, POCKET_THROUGH[0], "0", str(POCKET_THROUGH[1]), POCKET_THROUGH[2]),
        (POCKET_EDGE, POCKET_LEFT[0], "0", str(POCKET_LEFT[1]), POCKET_LEFT[2]),
    ]
    for frm, to, fl, tl, idx in need:
        c = conns.get((frm, to, fl, tl))
        if c is None or (
            idx is not None and (c.get("tl"), c.get("linkIndex")) != (POCKET_TLS, str(idx))
        ):
            raise ScenarioError(
                f"repair does not apply to {net_file}: connection {frm}_{fl} -> {to}_{tl} differs"
            )


def overlay(net_file: Path) -> dict[str, str]:
    """The plain-XML overlay (``nod``, ``edg``, ``con``, ``tll`` file texts) for ``net_file``.

    Pure function of the network bytes: node shapes and signal programs are copied from the
    network itself; the fix is ``towne_rd_left_pocket`` (module docstring)."""
    try:
        net = ET.parse(net_file).getroot()
    except ET.ParseError as exc:
        raise ScenarioError(f"cannot read network {net_file}: {exc}") from exc
    _check_pocket(net, net_file)
    nodes = ET.Element("nodes")
    for j in net.iter("junction"):
        if j.get("type") != "internal" and j.get("shape"):
            ET.SubElement(nodes, "node", {"id": j.get("id", ""), "shape": j.get("shape", "")})
    edges = ET.Element("edges")
    ET.SubElement(edges, "edge", {"id": POCKET_EDGE, "numLanes": "2"})
    cons = ET.Element("connections")
    thr_to, thr_lane, _ = POCKET_THROUGH
    left_to, left_lane, _ = POCKET_LEFT
    old = [
        (POCKET_FEEDER, POCKET_EDGE, POCKET_FEEDER_LANE, 0),
        (POCKET_EDGE, thr_to, 0, thr_lane),
        (POCKET_EDGE, left_to, 0, left_lane),
    ]
    new = [
        (POCKET_FEEDER, POCKET_EDGE, POCKET_FEEDER_LANE, 0),
        (POCKET_FEEDER, POCKET_EDGE, POCKET_FEEDER_LANE, 1),
        (POCKET_EDGE, thr_to, 0, thr_lane),
        (POCKET_EDGE, left_to, 1, left_lane),
    ]
    for tag, rows in (("delete", old), ("connection", new)):
        for frm, to, fl, tl in rows:
            ET.SubElement(
                cons, tag, {"from": frm, "to": to, "fromLane": str(fl), "toLane": str(tl)}
            )
    tll = ET.Element("tlLogics")
    for logic in net.iter("tlLogic"):
        copy = ET.SubElement(tll, "tlLogic", dict(logic.attrib))
        for child in logic:
            ET.SubElement(copy, child.tag, dict(child.attrib))
    for fl, (to, tl, idx) in ((0, POCKET_THROUGH), (1, POCKET_LEFT)):
        ET.SubElement(
            tll,
            "connection",
            {
                "from": POCKET_EDGE,
                "to": to,
                "fromLane": str(fl),
                "toLane": str(tl),
                "tl": POCKET_TLS,
                "linkIndex": str(idx),
            },
        )
    return {"nod": _xml(nodes), "edg": _xml(edges), "con": _xml(cons), "tll": _xml(tll)}


def _netconvert_version() -> str:
    proc = subprocess.run(
        [_binary("netconvert"), "--version"], capture_output=True, text=True, check=False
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
    result = RepairedNetwork(out, (), (), FIXES, digest)
    if out.exists():
        return result
    cache.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="acclab-repair-") as tmp:
        t = Path(tmp)
        for k, text in parts.items():
            (t / f"overlay.{k}.xml").write_text(text)
        cmd = [
            _binary("netconvert"),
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
            f"<!-- acclab repair v{REPAIR_VERSION} ({', '.join(FIXES)}) of {net_file.name}, "
            f"key {digest}; see simulators/sumo/repair.py -->\n"
        )
        text = decl + "\n\n" + header + _HEADER.sub("", body, count=1).lstrip()
        fd, part = tempfile.mkstemp(dir=cache, prefix=".moco-repaired-", suffix=".part")
        os.close(fd)
        Path(part).write_text(text)
        os.replace(part, out)
    return result
