"""An external scenario directory: a SUMO network with flows and turn ratios.

A directory (e.g. the North Bethesda network of the paper's authors) holds:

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
- The flows name no vehicle types: every vehicle drives as one of acclab's cars (the
  paper's setup, kept by design for this kind of scenario).
"""

from __future__ import annotations

import subprocess
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from simulators.sumo.actuated import actuated_additional
from simulators.sumo.binaries import binary
from simulators.sumo.config import SumoConfig
from simulators.sumo.errors import ScenarioError, tool_error
from simulators.sumo.inputs import directory_files
from simulators.sumo.repair import repair_network
from simulators.sumo.scenario import Scenario, Trip, check_labels, read_meta, read_net

# Facts from the North Bethesda scenario's SOURCE.md (the authors' runner and route scripts).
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


def build(config: SumoConfig, seed: int) -> Scenario:
    """The :class:`Scenario` of a scenario directory for one seed (see the module docstring)."""
    directory = Path(config.scenario).expanduser()
    if not directory.is_dir():
        raise ScenarioError(f"scenario directory not found: {directory}")
    authors_net, flows_file, turns_file = directory_files(directory)
    authors_net_name = authors_net.name  # the routes of SOURCE.md go with the authors' network
    name, net_file = directory.name, authors_net
    if config.network == "repaired":
        # Routes stay drawn on the authors' network (below): jtrrouter draws some routes
        # differently on any netconvert rebuild, while the repair keeps every edge and
        # edge-to-edge connection, so both variants run the same demand. The repair needs
        # no SUMO or jtrrouter option (RepairedNetwork.sumo_options is empty, checked).
        repaired = repair_network(directory, Path(config.cache_dir).expanduser())
        if repaired.sumo_options or repaired.jtrrouter_options:
            raise ScenarioError("the repaired network needs options this scenario cannot pass")
        name, net_file = f"{directory.name}-repaired", repaired.net_file
    edges, signals = read_net(net_file)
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
            binary("jtrrouter"),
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
