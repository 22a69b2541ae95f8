"""Scenarios: the generated arterial or an external SUMO network with flows and turn ratios.

A :class:`Scenario` is everything a run needs besides the vehicle types: the network file,
the vehicles (:class:`~simulators.sumo.arterial.Trip`), the signalized junctions with their
incoming lanes (where the stop-bar detectors go), and the platooning edge sets.

External scenario directory (e.g. ``../shared/data/north_bethesda``):

- exactly one ``*.net.xml``; flows ``*.flows.xml`` (``<flow from=... number=...>``) and
  turn ratios ``*.turn.xml`` / ``*.turns.xml``; routes are generated with ``jtrrouter``
  (``--accept-all-destinations --remove-loops true``, the authors' options, plus
  ``--seed``) into a temporary directory; flows are scaled by ``demand_scale``.
- optional ``acclab.json``: ``{"routes": {"A": [edges], ...}, "platoon_links":
  {"base": [edges], "extra": [edges]}}``. Without it, the North Bethesda network
  (``moco.net.xml``) gets the routes and platoon links of its SOURCE.md; any other network
  has no labelled routes and platoon links only when listed explicitly.
- A vehicle's route label is the first labelled route whose edges all lie in the vehicle's
  route (SOURCE.md's rule), else ``other``.
- The flows file sets the demand period; vehicles scheduled at or after ``duration_s`` are
  dropped (so short test runs are possible).

A standard SUMO scenario, a ``.sumocfg`` file, is built by :mod:`simulators.sumo.sumocfg`
(``scenario`` ending in ``.sumocfg``). :func:`scenario_input_files` lists every file a
scenario reads (for the batch identity).
"""

from __future__ import annotations

import json
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simulators.sumo import arterial
from simulators.sumo.arterial import Trip
from simulators.sumo.config import SumoConfig
from simulators.sumo.errors import ScenarioError, tool_error

# Facts from the authors' runner and route scripts of the North Bethesda scenario.
MOCO_ROUTES: dict[str, tuple[str, ...]] = {
    "A": ("116069075#0", "-50846720#10", "-50846720#4", "-50846720#1.35", "-143009954"),
    "B": ("116069075#0", "50846755#0", "50846755#2.0", "50846755#3.65"),
}
MOCO_BASE_LINKS = (
    "116069075#0",
    "116069075#0.376",
    "116069075#1",
    "116069075#1.264",
    "116069075#1.338",
    "5982169#1",
    "5982169#0.394",
    "5982169#0",
    "26467810",
    "116069186#1.128",
    "116069186#1.112",
)
MOCO_EXTRA_LINKS = ("-50846720#6.20", "50846755#0.671", "50846755#2.0", "50846755#2.0.590")


@dataclass(frozen=True)
class SignalInfo:
    """One signalized junction: its id, incoming (approach) lanes with their lengths, and the
    incoming edge of each link index (the positions of the signal's state string)."""

    tls_id: str
    in_lanes: tuple[tuple[str, float], ...]
    link_edges: tuple[str, ...] = ()

    @property
    def in_edges(self) -> tuple[str, ...]:
        return tuple(sorted({lane.rsplit("_", 1)[0] for lane, _ in self.in_lanes}))


@dataclass(frozen=True)
class Scenario:
    """A ready-to-run scenario (network, demand, signals, platooning edges)."""

    name: str
    net_file: Path
    trips: tuple[Trip, ...]
    signals: tuple[SignalInfo, ...]
    edges: frozenset[str]
    link_sets: dict[str, tuple[str, ...]] = field(default_factory=dict)
    # Extra SUMO additional files (a .sumocfg's signal programs, detectors, ...), loaded after
    # the run's own detector file.
    additional_files: tuple[Path, ...] = ()

    def platoon_edges(self, links: str | tuple[str, ...]) -> frozenset[str]:
        """The enabled platooning edges for a ``platoon_links`` setting; unknown edges raise.

        ``"auto"`` gives no edges: the config only allows it where no platoon forms (ACC runs,
        share 0); CACC runs carry the edge list the pipeline chose."""
        if links in ("none", "auto"):
            return frozenset()
        if isinstance(links, str):
            base = self.link_sets.get("base", ())
            chosen = base if links == "base" else base + self.link_sets.get("extra", ())
        else:
            chosen = links
        unknown = sorted(set(chosen) - self.edges)
        if unknown:
            raise ScenarioError(f"unknown edge in platoon links: {unknown[0]}")
        return frozenset(chosen)


def _read_net(net_file: Path) -> tuple[frozenset[str], tuple[SignalInfo, ...]]:
    _net, edges, signals = load_net(net_file)
    return edges, signals


def load_net(net_file: Path) -> tuple[Any, frozenset[str], tuple[SignalInfo, ...]]:
    """The sumolib network, its edge ids and its signals (incoming lanes, link edges)."""
    import sumolib

    try:
        net = sumolib.net.readNet(str(net_file), withInternal=False)
    except Exception as exc:  # sumolib raises whatever its SAX parser raises
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ScenarioError(f"cannot read network {net_file}: {first}") from exc
    edges = frozenset(e.getID() for e in net.getEdges())
    if not edges:
        raise ScenarioError(f"network {net_file} has no edges")
    signals = []
    for tls in sorted(net.getTrafficLights(), key=lambda x: x.getID()):
        lanes = {}
        by_index: dict[int, str] = {}
        for in_lane, _out, idx in tls.getConnections():
            lanes[in_lane.getID()] = in_lane.getLength()
            by_index[idx] = in_lane.getEdge().getID()
        n_links = max(by_index, default=-1) + 1
        link_edges = tuple(by_index.get(i, "") for i in range(n_links))
        signals.append(SignalInfo(tls.getID(), tuple(sorted(lanes.items())), link_edges))
    return net, edges, tuple(signals)


def _arterial(config: SumoConfig, seed: int) -> Scenario:
    net_file = arterial.build_network(config.arterial, config.cache_dir)
    edges, signals = _read_net(net_file)
    seeded = config.model_copy(update={"seed": seed})
    return Scenario(
        name="arterial",
        net_file=net_file,
        trips=tuple(arterial.generate_demand(seeded)),
        signals=signals,
        edges=edges,
        link_sets={"base": arterial.BASE_LINKS, "extra": arterial.EXTRA_LINKS},
    )


def _one(directory: Path, patterns: tuple[str, ...], what: str) -> Path:
    found = sorted({p for pat in patterns for p in directory.glob(pat)})
    if len(found) != 1:
        names = ", ".join(p.name for p in found) or "none"
        raise ScenarioError(f"scenario {directory} needs exactly one {what} file, found {names}")
    return found[0]


def _scaled_flows(flows_file: Path, scale: float, out: Path) -> None:
    try:
        tree = ET.parse(flows_file)
    except ET.ParseError as exc:
        raise ScenarioError(f"cannot read flows {flows_file}: {exc}") from exc
    for flow in tree.getroot().iter("flow"):
        if "number" in flow.attrib and scale != 1.0:
            flow.set("number", str(round(float(flow.get("number", "0")) * scale)))
    tree.write(out)


def _parse_routes(route_file: Path, labels: dict[str, tuple[str, ...]]) -> list[Trip]:
    trips = []
    for veh in ET.parse(route_file).getroot().iter("vehicle"):
        route = veh.find("route")
        if route is None:
            continue
        edges = tuple(route.get("edges", "").split())
        edge_set = set(edges)
        label = next((k for k, r in labels.items() if edge_set.issuperset(r)), "other")
        trips.append(Trip(veh.get("id", ""), float(veh.get("depart", "0")), label, edges))
    trips.sort(key=lambda tr: (tr.depart_s, tr.veh_id))
    return trips


def read_meta(
    meta_file: Path,
) -> tuple[dict[str, tuple[str, ...]], dict[str, tuple[str, ...]]]:
    """User route labels and platoon link sets of an ``acclab.json`` file."""
    try:
        meta = json.loads(meta_file.read_text())
        labels = {str(k): tuple(v) for k, v in meta.get("routes", {}).items()}
        link_sets = {str(k): tuple(v) for k, v in meta.get("platoon_links", {}).items()}
    except (json.JSONDecodeError, AttributeError, TypeError) as exc:
        raise ScenarioError(f"cannot read {meta_file}: {exc}") from exc
    return labels, link_sets


def check_labels(labels: dict[str, tuple[str, ...]], edges: frozenset[str]) -> None:
    """Every edge of a user-named route exists in the network."""
    for name, route in labels.items():
        unknown = sorted(set(route) - edges)
        if unknown:
            raise ScenarioError(f"unknown edge in route {name}: {unknown[0]}")


def _external_files(directory: Path) -> tuple[Path, Path, Path]:
    net_file = _one(directory, ("*.net.xml",), "*.net.xml")
    flows_file = _one(directory, ("*.flows.xml",), "*.flows.xml")
    turns_file = _one(directory, ("*.turn.xml", "*.turns.xml"), "*.turn.xml")
    return net_file, flows_file, turns_file


def _external(config: SumoConfig, seed: int) -> Scenario:
    directory = Path(config.scenario).expanduser()
    if not directory.is_dir():
        raise ScenarioError(f"scenario directory not found: {directory}")
    authors_net, flows_file, turns_file = _external_files(directory)
    authors_net_name = authors_net.name  # the routes of SOURCE.md go with the authors' network
    name, net_file = directory.name, authors_net
    if config.network == "repaired":
        from simulators.sumo.repair import repair_network

        # Routes stay drawn on the authors' network (below): jtrrouter draws some routes
        # differently on any netconvert rebuild, while the repair keeps every edge and
        # edge-to-edge connection, so both variants run the same demand. The repair needs
        # no SUMO or jtrrouter option (RepairedNetwork.sumo_options is empty, checked).
        repaired = repair_network(directory, Path(config.cache_dir).expanduser())
        if repaired.sumo_options or repaired.jtrrouter_options:
            raise ScenarioError("the repaired network needs options this scenario cannot pass")
        name, net_file = f"{directory.name}-repaired", repaired.net_file
    edges, signals = _read_net(net_file)
    meta_file = directory / "acclab.json"
    if meta_file.exists():
        labels, link_sets = read_meta(meta_file)
    elif authors_net_name == "moco.net.xml":
        labels, link_sets = dict(MOCO_ROUTES), {"base": MOCO_BASE_LINKS, "extra": MOCO_EXTRA_LINKS}
    else:
        labels, link_sets = {}, {}
    check_labels(labels, edges)
    with tempfile.TemporaryDirectory(prefix="acclab-jtr-") as tmp:
        flows = Path(tmp) / "flows.xml"
        _scaled_flows(flows_file, config.demand_scale, flows)
        out = Path(tmp) / "routes.rou.xml"
        cmd = [
            arterial._binary("jtrrouter"),
            "--flows",
            str(flows),
            "--net",
            str(authors_net),
            "--turns",
            str(turns_file),
            "--output-file",
            str(out),
            "--accept-all-destinations",
            "--remove-loops",
            "true",
            "--seed",
            str(seed),
            "--no-warnings",
            "--no-step-log",
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0 or not out.exists():
            raise ScenarioError(f"jtrrouter failed: {tool_error(proc.stderr or proc.stdout)}")
        trips = [tr for tr in _parse_routes(out, labels) if tr.depart_s < config.duration_s]
    if not trips:
        raise ScenarioError(f"scenario {directory} generated no vehicles")
    additional: tuple[Path, ...] = ()
    if config.signals == "actuated":
        from simulators.sumo.actuated import actuated_additional

        additional = (
            actuated_additional(
                directory,
                net_file,
                Path(config.cache_dir).expanduser(),
                config.actuated_max_gap_from,
            ),
        )
    return Scenario(
        name=name,
        net_file=net_file,
        trips=tuple(trips),
        signals=signals,
        edges=edges,
        link_sets=link_sets,
        additional_files=additional,
    )


def build_scenario(config: SumoConfig, seed: int | None = None) -> Scenario:
    """Build (or load from cache) the scenario of ``config`` for one seed."""
    s = config.seed if seed is None else seed
    if config.scenario == "arterial":
        return _arterial(config, s)
    if is_sumocfg(config):
        from simulators.sumo import sumocfg

        return sumocfg.build(config, s)
    return _external(config, s)


def is_sumocfg(config: SumoConfig) -> bool:
    """Whether the scenario is a SUMO ``.sumocfg`` file (else the arterial or a directory)."""
    return config.scenario != "arterial" and str(config.scenario).endswith(".sumocfg")


def scenario_input_files(config: SumoConfig) -> list[Path]:
    """Every input file the scenario of ``config`` reads, for the batch identity.

    The generated arterial reads none (it is a function of the config). A directory: its
    net, flows and turns files and ``acclab.json`` when present. A ``.sumocfg``: the file,
    its net, route and additional files and the ``acclab.json`` sidecar when present
    (:func:`simulators.sumo.sumocfg.input_files`). Files that do not exist are left out
    (``build_scenario`` reports them); raises :class:`ScenarioError` when the directory
    layout is broken.
    """
    if config.scenario == "arterial":
        return []
    if is_sumocfg(config):
        from simulators.sumo import sumocfg

        return sumocfg.input_files(Path(config.scenario).expanduser())
    directory = Path(config.scenario).expanduser()
    if not directory.is_dir():
        raise ScenarioError(f"scenario directory not found: {directory}")
    files = list(_external_files(directory))
    if config.signals == "actuated" and (directory / "actuated_signals_cfg.xml").exists():
        files.append(directory / "actuated_signals_cfg.xml")
    if (directory / "acclab.json").exists():
        files.append(directory / "acclab.json")
    return [f.resolve() for f in files]
