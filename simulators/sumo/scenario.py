"""What a run needs of a scenario besides the vehicle types, and how it is read.

A :class:`Scenario` is the network file, the vehicles (:class:`Trip`), the signalized
junctions with their incoming lanes (where the stop-bar detectors go), and the platooning
edge sets. It is built by one module per kind of scenario: :mod:`simulators.sumo.arterial`
(the generated arterial), :mod:`simulators.sumo.directory` (a directory with a network,
flows and turn ratios) and :mod:`simulators.sumo.sumocfg` (a standard ``.sumocfg``);
:func:`simulators.sumo.build.build_scenario` picks the one of a config. This module holds
what they share: the types, reading a network and reading an ``acclab.json`` sidecar
(``{"routes": {"A": [edges], ...}, "platoon_links": {"base": [edges], "extra": [edges]}}``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simulators.sumo.errors import ScenarioError


@dataclass(frozen=True)
class Trip:
    """One vehicle of a scenario: id, scheduled depart time (SUMO's clock), route label and
    edges; for a ``.sumocfg`` run with its own vehicle types also the scenario's vType id,
    its vClass, the scenario's route id (empty for trips and inline routes) and whether it
    may be equipped (its vClass is one of ``equipped_vclasses`` and every edge of its route
    admits passenger cars). Empty ``vtype_id``: the vehicle runs as one of acclab's types."""

    veh_id: str
    depart_s: float
    route: str
    edges: tuple[str, ...]
    vtype_id: str = ""
    vclass: str = "passenger"
    route_id: str = ""
    equippable: bool = True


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
    # SUMO's clock at the start of the run (a .sumocfg's begin); event times are seconds
    # after it.
    begin_s: float = 0.0
    # A .sumocfg run with its own vehicle types: the routed demand (duarouter's output, every
    # vehicle, person and vType of the scenario), the scenario's own SUMO options
    # ("--name", "value", ...) and what acclab changed against the scenario (one line each).
    routes_xml: bytes | None = None
    sumo_options: tuple[str, ...] = ()
    changes: tuple[str, ...] = ()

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


def read_net(net_file: Path) -> tuple[frozenset[str], tuple[SignalInfo, ...]]:
    """The edge ids and signals of a network (:func:`load_net` without the sumolib net)."""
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
