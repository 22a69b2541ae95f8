r"""The project's own scenario: a signalized arterial shaped like the paper's case study.

Layout (one-way main road, eastbound, SUMO plain XML built with netconvert)::

    O --m0-- J1 --m1-- J2 --m2-- J3 --a3-- J4A --a4-- J5A --a5--\
                                  \                               D
                                   b3-- J4B --b4-- J5B --b5------/

- 7 signalized intersections J1, J2, J3, J4A, J5A, J4B, J5B. The main road (2 lanes,
  route B 2 lanes, route A 1 lane) splits at J3 into route A (``a3..a5``) and route B
  (``b3..b5``); both end at the common destination node D.
- Every intersection has a two-way cross street (1 lane each way) with its own demand,
  through movements only (no turns), so that each signal has exactly two conflicting
  streams and a two-phase fixed-time plan.
- J2 is the bottleneck: its approach ``m1`` is sized to store ``bottleneck_storage_veh``
  standing ordinary vehicles (2 lanes at ``jam_spacing_m`` per vehicle), its main
  green is short and its cross street heavy, so that at 0 % equipped vehicles the main
  green cannot serve the demand and the queue fills the storage and spills back.
- The main road is one-way: the studied O-D pair is eastbound, and a westbound stream
  would only take signal time that the fixed plans already give to the cross streets
  (choice recorded; the paper's network is two-way).
- Platooning links: "base" = ``m1, m2`` (approach to and departure from the bottleneck,
  the paper's "P" links); "extra" adds ``a3, b3`` (approaches to the first intersection
  after the split on each route, the paper's "(P)" links).

Demand is generated here too, as explicit vehicles (not flows), so that vehicle ids,
depart times and places and routes depend only on the seed: per source a Poisson process
over the demand hour (exponential headways from ``numpy.random.default_rng``); main-road
vehicles take route A with probability ``route_a_fraction``.
"""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simulators.sumo.binaries import binary
from simulators.sumo.config import ArterialConfig, SumoConfig
from simulators.sumo.errors import ScenarioError, tool_error
from simulators.sumo.scenario import Scenario, Trip, read_net

JUNCTIONS = ("J1", "J2", "J3", "J4A", "J5A", "J4B", "J5B")
ROUTE_A = ("m0", "m1", "m2", "a3", "a4", "a5")
ROUTE_B = ("m0", "m1", "m2", "b3", "b4", "b5")
BASE_LINKS = ("m1", "m2")
EXTRA_LINKS = ("a3", "b3")
BOTTLENECK = "J2"
NETCONVERT_OPTIONS = (
    "--no-turnarounds",
    "true",
    "--offset.disable-normalization",
    "true",
    "--junctions.corner-detail",
    "0",
    "--tls.discard-simple",
    "false",
)
# Main-road approach (in, out) edges per junction.
_MAIN = {
    "J1": ("m0", "m1"),
    "J2": ("m1", "m2"),
    "J3": ("m2", None),
    "J4A": ("a3", "a4"),
    "J5A": ("a4", "a5"),
    "J4B": ("b3", "b4"),
    "J5B": ("b4", "b5"),
}
_CROSS_HALF_M = 250.0


@dataclass(frozen=True)
class PlainNetwork:
    """The plain-XML sources of the arterial, as text."""

    nodes: str
    edges: str
    connections: str
    tls: str

    def digest(self) -> str:
        h = hashlib.sha256()
        for part in (self.nodes, self.edges, self.connections, self.tls, *NETCONVERT_OPTIONS):
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()[:16]


def _positions(art: ArterialConfig) -> dict[str, tuple[float, float]]:
    # Storage: 2 lanes of standing ordinary vehicles at the jam spacing, plus ~14 m of
    # junction area cut from the edge at both ends by netconvert.
    bottleneck_m = math.ceil(art.bottleneck_storage_veh / 2) * art.jam_spacing_m + 14.0
    x1 = 400.0
    x2 = x1 + bottleneck_m
    x3 = x2 + 350.0
    return {
        "O": (0.0, 0.0),
        "J1": (x1, 0.0),
        "J2": (x2, 0.0),
        "J3": (x3, 0.0),
        "J4A": (x3 + 400.0, 0.0),
        "J5A": (x3 + 800.0, 0.0),
        "J4B": (x3 + 300.0, 400.0),
        "J5B": (x3 + 700.0, 400.0),
        "D": (x3 + 1200.0, 200.0),
    }


def plain_network(art: ArterialConfig) -> PlainNetwork:
    """Generate nodes, edges, connections and signal programs as SUMO plain XML."""
    pos = _positions(art)
    v = f"{art.speed_limit_m_s:.2f}"
    nodes = ["<nodes>"]
    for nid, (x, y) in pos.items():
        kind = "traffic_light" if nid in JUNCTIONS else "priority"
        tl = f' tl="{nid}"' if nid in JUNCTIONS else ""
        nodes.append(f'  <node id="{nid}" x="{x:.1f}" y="{y:.1f}" type="{kind}"{tl}/>')
    for j in JUNCTIONS:
        x, y = pos[j]
        nodes.append(f'  <node id="N{j}" x="{x:.1f}" y="{y + _CROSS_HALF_M:.1f}" type="priority"/>')
        nodes.append(f'  <node id="S{j}" x="{x:.1f}" y="{y - _CROSS_HALF_M:.1f}" type="priority"/>')
    nodes.append("</nodes>")

    main_edges = [
        ("m0", "O", "J1", 2),
        ("m1", "J1", "J2", 2),
        ("m2", "J2", "J3", 2),
        ("a3", "J3", "J4A", 1),
        ("a4", "J4A", "J5A", 1),
        ("a5", "J5A", "D", 1),
        ("b3", "J3", "J4B", 2),
        ("b4", "J4B", "J5B", 2),
        ("b5", "J5B", "D", 2),
    ]
    edges = ["<edges>"]
    for eid, a, b, n in main_edges:
        edges.append(
            f'  <edge id="{eid}" from="{a}" to="{b}" numLanes="{n}" speed="{v}" priority="3"/>'
        )
    for j in JUNCTIONS:
        for eid, a, b in (
            (f"c{j}n_in", f"N{j}", j),
            (f"c{j}s_out", j, f"S{j}"),
            (f"c{j}s_in", f"S{j}", j),
            (f"c{j}n_out", j, f"N{j}"),
        ):
            edges.append(
                f'  <edge id="{eid}" from="{a}" to="{b}" numLanes="1" speed="{v}" priority="2"/>'
            )
    edges.append("</edges>")

    # Connections per junction: main first, then the cross street; link index = order.
    cons = ["<connections>"]
    tls = ["<tlLogics>"]
    for k, j in enumerate(JUNCTIONS):
        m_in, m_out = _MAIN[j]
        links: list[tuple[str, str, int, int, bool]] = []  # from, to, fromLane, toLane, main
        if j == "J3":
            links += [("m2", "a3", 0, 0, True), ("m2", "b3", 0, 0, True), ("m2", "b3", 1, 1, True)]
        else:
            n_lanes = 1 if m_in.startswith("a") else 2
            links += [(m_in, m_out, lane, lane, True) for lane in range(n_lanes)]
        links += [
            (f"c{j}n_in", f"c{j}s_out", 0, 0, False),
            (f"c{j}s_in", f"c{j}n_out", 0, 0, False),
        ]
        green_s = art.main_green_s[k]
        cross_s = art.cycle_s - green_s - 2 * (art.yellow_s + art.all_red_s)
        tls.append(
            f'  <tlLogic id="{j}" type="static" programID="0" offset="{art.offsets_s[k]:.1f}">'
        )
        phases = [
            (green_s, "G", "r"),
            (art.yellow_s, "y", "r"),
            (art.all_red_s, "r", "r"),
            (cross_s, "r", "G"),
            (art.yellow_s, "r", "y"),
            (art.all_red_s, "r", "r"),
        ]
        for dur, main_c, cross_c in phases:
            if dur <= 0:
                continue
            state = "".join(main_c if m else cross_c for *_, m in links)
            tls.append(f'    <phase duration="{dur:.1f}" state="{state}"/>')
        tls.append("  </tlLogic>")
        for idx, (a, b, fl, tl_, _) in enumerate(links):
            cons.append(f'  <connection from="{a}" to="{b}" fromLane="{fl}" toLane="{tl_}"/>')
            tls.append(
                f'  <connection from="{a}" to="{b}" fromLane="{fl}" toLane="{tl_}"'
                f' tl="{j}" linkIndex="{idx}"/>'
            )
    cons.append("</connections>")
    tls.append("</tlLogics>")
    return PlainNetwork(
        nodes="\n".join(nodes) + "\n",
        edges="\n".join(edges) + "\n",
        connections="\n".join(cons) + "\n",
        tls="\n".join(tls) + "\n",
    )


def build_network(art: ArterialConfig, cache_dir: Path) -> Path:
    """Build (or reuse) the arterial's .net.xml, cached under ``cache_dir`` by input hash.

    The cache file is ``arterial-<16 hex of sha256(plain XML + netconvert options)>.net.xml``;
    it is written to a temporary name and renamed, so concurrent builds are safe.
    """
    plain = plain_network(art)
    cache_dir = Path(cache_dir).expanduser()
    out = cache_dir / f"arterial-{plain.digest()}.net.xml"
    if out.exists():
        return out
    cache_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="acclab-netconvert-") as tmp:
        t = Path(tmp)
        files = {}
        for name, text in (
            ("nod", plain.nodes),
            ("edg", plain.edges),
            ("con", plain.connections),
            ("tll", plain.tls),
        ):
            files[name] = t / f"arterial.{name}.xml"
            files[name].write_text(text)
        tmp_out = t / "arterial.net.xml"
        cmd = [
            binary("netconvert"),
            "-n",
            str(files["nod"]),
            "-e",
            str(files["edg"]),
            "-x",
            str(files["con"]),
            "-i",
            str(files["tll"]),
            "-o",
            str(tmp_out),
            *NETCONVERT_OPTIONS,
            "--no-warnings",
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0 or not tmp_out.exists():
            raise ScenarioError(f"netconvert failed: {tool_error(proc.stderr or proc.stdout)}")
        fd, part = tempfile.mkstemp(dir=cache_dir, prefix=".arterial-", suffix=".part")
        os.close(fd)
        Path(part).write_bytes(tmp_out.read_bytes())
        os.replace(part, out)
    return out


def _poisson_times(rng: np.random.Generator, rate_veh_h: float, duration_s: float) -> list[float]:
    if rate_veh_h <= 0:
        return []
    mean_headway_s = 3600.0 / rate_veh_h
    times: list[float] = []
    t = float(rng.exponential(mean_headway_s))
    while t < duration_s:
        times.append(round(t, 1))
        t += float(rng.exponential(mean_headway_s))
    return times


def generate_demand(config: SumoConfig) -> list[Trip]:
    """The arterial's vehicles, sorted by depart time, a function of the seed only.

    One independent generator per source (seeded from ``(seed, source index)``), so that
    changing one source's rate does not move the other sources' vehicles.
    """
    art = config.arterial
    scale = config.demand_scale
    trips: list[Trip] = []
    rng = np.random.default_rng([config.seed, 0])
    for i, t in enumerate(_poisson_times(rng, art.main_demand_veh_h * scale, config.duration_s)):
        is_a = bool(rng.random() < art.route_a_fraction)
        trips.append(Trip(f"main.{i}", t, "A" if is_a else "B", ROUTE_A if is_a else ROUTE_B))
    for k, j in enumerate(JUNCTIONS):
        rate = art.bottleneck_cross_demand_veh_h if j == BOTTLENECK else art.cross_demand_veh_h
        for d, (e_in, e_out) in enumerate(
            ((f"c{j}n_in", f"c{j}s_out"), (f"c{j}s_in", f"c{j}n_out"))
        ):
            label = f"{j}_{'ns' if d == 0 else 'sn'}"
            rng = np.random.default_rng([config.seed, 1 + 2 * k + d])
            for i, t in enumerate(_poisson_times(rng, rate * scale, config.duration_s)):
                trips.append(Trip(f"{label}.{i}", t, label, (e_in, e_out)))
    trips.sort(key=lambda tr: (tr.depart_s, tr.veh_id))
    return trips


def build(config: SumoConfig, seed: int) -> Scenario:
    """The arterial :class:`Scenario` for one seed (network from the cache)."""
    net_file = build_network(config.arterial, config.cache_dir)
    edges, signals = read_net(net_file)
    seeded = config.model_copy(update={"seed": seed})
    return Scenario(
        name="arterial",
        net_file=net_file,
        trips=tuple(generate_demand(seeded)),
        signals=signals,
        edges=edges,
        link_sets={"base": BASE_LINKS, "extra": EXTRA_LINKS},
    )
