"""A standard SUMO scenario (a ``.sumocfg`` file) as an acclab :class:`Scenario`.

``SumoConfig(scenario="path/to/x.sumocfg")`` runs the scenario the way SUMO runs it, with
acclab's vehicle classes, platoon manager, stop-bar detectors and event log. Choices
recorded here (docs/sumo.md lists what acclab keeps and what it changes):

- **Reading the file**: :func:`simulators.sumo.sumocfg_options.read_sumocfg` (SUMO's own
  option parsing; file lists as SUMO reads them).
- **Vehicles**: the route files (vehicles, trips, flows, routes, route and vType
  distributions) and the vehicles of the additional files are expanded into explicit
  vehicles with explicit routes by ``duarouter`` (``--begin <begin> --end <begin +
  duration_s> --seed <seed>``, ``--ignore-errors`` when the file sets
  ``ignore-route-errors``, the file's demand options such as ``xml-validation``,
  ``--scale`` = the file's ``scale`` times ``demand_scale``). Flow vehicles keep SUMO's ids
  (``<flow id>.<n>``); distributions are drawn by duarouter with the run's seed, so the
  demand is a function of the seed only (as for the other scenarios).
  ``vehicle_types="scenario"`` (default): duarouter's output is the run's route file, every
  vehicle, vType, person and stop as the scenario gives them; equipped vehicles (a vClass in
  ``equipped_vclasses``, a route open to passenger cars) get acclab's ``acc``/``cacc``
  vType; the file's other SUMO options run as given (:func:`scenario_sumo_options`).
  ``vehicle_types="paper"``: every kept vehicle drives as one of the paper's cars (acclab's
  vTypes, ``departLane="best" departSpeed="max"``, no stops); vehicles of a non-car class
  (anything outside :data:`CAR_VCLASSES`), with a non-numeric depart (``triggered``), or
  whose route uses an edge closed to passenger cars are left out; persons and containers
  too. Either way the changes are counted for the run's warnings.
- **Travel-time classes** (``route=`` in the depart/arrive events): a user-named route of
  the ``acclab.json`` sidecar (``<stem>.acclab.json``, else ``acclab.json`` beside the
  ``.sumocfg``; same format as for a directory scenario: ``{"routes": {"A": [edges]},
  "platoon_links": {"base": [edges], "extra": [edges]}}``) when the vehicle's route contains
  all its edges (first match), else the scenario's own route id or route-distribution id
  the vehicle (or its flow) references, else ``other`` (all trips without a named route).
  ``;`` and ``=`` in ids become ``_`` (they separate the event detail's fields).
- **Additional files** (signal programs, detectors, rerouters, bus stops, ...) are kept in
  the SUMO command line, so the scenario's signal programs run. They are loaded from copies
  in the build cache (``<cache_dir>/sumocfg/<stem>-<sha256>.add.xml``): the copies have
  their vehicles, trips, flows, persons and containers removed (those are in the expanded
  route file; with the scenario's own vehicle types its vTypes too) and every output
  attribute (``file``, ``output``, ``dest``) pointed at ``/dev/null``, so a run writes no
  file (the simulator contract). acclab's own detectors (``e1_<lane>``) are added at every
  signalized approach as for the other scenarios.
- **Time**: the run starts at the file's ``begin`` (nothing before it is simulated or
  logged; event times are seconds after ``begin``); ``duration_s`` is the demand period
  after ``begin`` (default ``end - begin``, see :class:`~simulators.sumo.config.SumoConfig`).
- **Errors**: one line, :class:`ScenarioError`, with SUMO's own first error line where
  SUMO reports one: a missing or broken ``.sumocfg`` (``sumo -C``), a missing or unreadable
  net (``sumo -n``), a missing or broken route file (``duarouter``); a file without route
  files or whose routes give no vehicle is acclab's own line (SUMO would just run empty).
- **Platoon links** ``"auto"``: :func:`select_platoon_links` picks them from the 0 % run's
  ``queue_lengths`` rows (the paper's rule: platoon at the bottleneck).
"""

from __future__ import annotations

import gzip
import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from simulators.sumo.binaries import binary
from simulators.sumo.config import SumoConfig
from simulators.sumo.errors import ScenarioError
from simulators.sumo.render import ACCLAB_VTYPES
from simulators.sumo.scenario import Scenario, Trip, check_labels, load_net, read_meta
from simulators.sumo.sumocfg_options import (
    SumocfgFiles,
    first_error,
    meta_file,
    read_sumocfg,
    run_tool,
)

# Demand elements: expanded by duarouter into the run's route file, removed from the copies
# of the additional files that SUMO loads.
DEMAND_TAGS = frozenset(
    {"vehicle", "trip", "flow", "person", "personFlow", "container", "containerFlow"}
)
TYPE_TAGS = frozenset({"vType", "vTypeDistribution"})
# Options of a .sumocfg that duarouter knows too and that change the demand it writes
# (passed on when the file sets them; "scale" is multiplied by demand_scale).
DUAROUTER_OPTIONS = frozenset(
    {
        "xml-validation",
        "xml-validation.net",
        "xml-validation.routes",
        "junction-taz",
        "mapmatch.distance",
        "mapmatch.junctions",
        "mapmatch.taz",
        "no-internal-links",
        "persontrip.ride-public-line",
        "persontrip.taxi.waiting-time",
        "persontrip.transfer.car-walk",
        "persontrip.transfer.taxi-walk",
        "persontrip.transfer.walk-taxi",
        "persontrip.walk-opposite-factor",
        "persontrip.walkfactor",
        "railway.max-train-length",
        "route-steps",
        "routing-algorithm",
        "astar.all-distances",
        "astar.landmark-distances",
        "scale-suffix",
        "weights.minor-penalty",
        "weights.priority-factor",
        "weights.random-factor",
        "weights.reversal-penalty",
        "weights.tls-penalty",
        "weights.turnaround-penalty",
    }
)
# Sections of a .sumocfg whose options acclab sets itself or does not want (files, outputs,
# time, seed, reports, GUI); the options of every other section run as the file gives them
# (vehicle_types "scenario"), but for those below.
OWN_SECTIONS = frozenset(
    {"input", "output", "time", "random_number", "report", "gui_only", "configuration", "state"}
)
KEPT_FROM_OWN_SECTIONS = frozenset(
    {"junction-taz", "xml-validation", "xml-validation.net", "xml-validation.routes"}
)
# Set by acclab (a config field, or applied by duarouter already) or not possible in an
# acclab run (the mesoscopic model has no car-following for the controllers).
ACCLAB_OPTIONS = frozenset({"time-to-teleport", "scale", "mesosim"})
# Attributes naming an output file in SUMO additional elements (detectors, edgeData,
# calibrators, timedEvent ``dest``): pointed at the null device in the copies.
OUTPUT_ATTRS = ("file", "output", "dest")
# vClasses that drive as one of the paper's cars; others (public transport, rail, two
# wheelers, pedestrians, ships, ...) are left out.
CAR_VCLASSES = frozenset(
    {
        "passenger",
        "private",
        "taxi",
        "evehicle",
        "delivery",
        "truck",
        "trailer",
        "emergency",
        "authority",
        "army",
        "vip",
        "hov",
        "custom1",
        "custom2",
    }
)
_DEFAULT_TYPE_CLASSES = {
    "DEFAULT_VEHTYPE": "passenger",
    "DEFAULT_TAXITYPE": "taxi",
    "DEFAULT_BIKETYPE": "bicycle",
    "DEFAULT_PEDTYPE": "pedestrian",
    "DEFAULT_RAILTYPE": "rail",
    "DEFAULT_CONTAINERTYPE": "ignoring",
}


def _sumo_error(args: Sequence[str], tmp_dir: Path) -> str | None:
    """SUMO's first error line when it loads ``args`` (only input options: writes nothing)."""
    cmd = [binary("sumo"), *args, "--begin", "0", "--end", "0"]
    cmd += ["--no-step-log", "true", "--no-warnings", "true"]
    proc = run_tool(cmd, tmp_dir)
    return first_error(proc.stderr + proc.stdout)


def _open(path: Path) -> IO[bytes]:
    return gzip.open(path, "rb") if path.suffix == ".gz" else path.open("rb")


def _parse(path: Path, what: str) -> ET.Element:
    try:
        with _open(path) as fh:
            return ET.parse(fh).getroot()
    except (OSError, ET.ParseError, EOFError) as exc:
        raise ScenarioError(f"cannot read {what} {path.name}: {exc}") from exc


def sanitized_additional(path: Path, cache_dir: Path, drop_types: bool = False) -> Path | None:
    """A copy of an additional file without demand elements and with outputs to /dev/null,
    in the build cache (named by content hash, written atomically); None when nothing is
    left. ``drop_types`` also removes its vTypes (a run with the scenario's own vehicle
    types has them in its route file, from duarouter)."""
    root = _parse(path, "additional file")
    removed = DEMAND_TAGS | TYPE_TAGS if drop_types else DEMAND_TAGS
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag in removed:
                parent.remove(child)
    for el in root.iter():
        for attr in OUTPUT_ATTRS:
            if attr in el.attrib:
                el.set(attr, os.devnull)
    if len(root) == 0:
        return None
    data = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    digest = hashlib.sha256(data).hexdigest()[:16]
    stem = path.name.split(".")[0] or "additional"
    out_dir = Path(cache_dir).expanduser() / "sumocfg"
    out = out_dir / f"{stem}-{digest}.add.xml"
    if not out.exists():
        out_dir.mkdir(parents=True, exist_ok=True)
        fd, part = tempfile.mkstemp(dir=out_dir, prefix=f".{stem}-", suffix=".part")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(part, out)
    return out


def _clean_label(label: str) -> str:
    return label.replace(";", "_").replace("=", "_")


def route_references(files: Iterable[Path]) -> dict[str, str]:
    """``{vehicle or flow id: route or routeDistribution id}`` for the demand elements that
    reference a named route (``route="..."``) in the given route/additional files."""
    refs: dict[str, str] = {}
    for f in files:
        for el in _parse(f, "route file").iter():
            if el.tag in ("vehicle", "flow", "trip") and el.get("route") and el.get("id"):
                refs[el.get("id", "")] = el.get("route", "")
    return refs


def _label_of(veh_id: str, refs: Mapping[str, str]) -> str | None:
    """The named route of a vehicle, or of the flow it came from (``<flow id>.<n>``)."""
    key = veh_id
    for _ in range(3):  # the vehicle id, its flow id, a scaled copy's flow id
        if key in refs:
            return refs[key]
        if "." not in key:
            return None
        key = key.rsplit(".", 1)[0]
    return None


def _duarouter(
    files: SumocfgFiles, config: SumoConfig, seed: int, out: Path, tmp_dir: Path
) -> None:
    """Route every demand element of the scenario for ``[begin, begin + duration_s)``."""
    assert files.net_file is not None
    cmd = [binary("duarouter"), "-n", str(files.net_file)]
    if files.route_files:
        cmd += ["-r", ",".join(str(f) for f in files.route_files)]
    if files.additional_files:
        cmd += ["-a", ",".join(str(f) for f in files.additional_files)]
    cmd += ["-o", str(out), "--alternatives-output", str(tmp_dir / "routes.alt.xml")]
    end_s = files.begin_s + config.duration_s
    cmd += ["--begin", f"{files.begin_s}", "--end", f"{end_s}"]
    cmd += ["--seed", str(seed), "--no-step-log", "true", "--no-warnings", "true"]
    if files.ignore_route_errors:
        cmd += ["--ignore-errors", "true"]
    for name, value in sorted(files.options.items()):
        if name in DUAROUTER_OPTIONS and value != "":
            cmd += [f"--{name}", value]
    scale = float(files.options.get("scale") or 1.0) * config.demand_scale
    if scale != 1.0:
        cmd += ["--scale", f"{scale}"]
    proc = run_tool(cmd, tmp_dir)
    if proc.returncode != 0 or not out.exists():
        line = first_error(proc.stderr + proc.stdout) or f"exit code {proc.returncode}"
        raise ScenarioError(f"duarouter cannot route {files.path.name}: {line}")


def scenario_sumo_options(
    files: SumocfgFiles, config: SumoConfig, seed: int
) -> tuple[tuple[str, ...], list[str]]:
    """The scenario's own SUMO options for a run with its vehicle types, and what acclab
    sets differently (one phrase each, for the run's warnings).

    Every option of the file runs as given except files, outputs, time, seed, reports and
    GUI settings (acclab's own: :data:`OWN_SECTIONS`, but :data:`KEPT_FROM_OWN_SECTIONS`),
    options naming an output file, and :data:`ACCLAB_OPTIONS`."""
    out: list[str] = []
    dropped_outputs = 0
    for name, value in files.options.items():
        section = files.sections.get(name, "")
        is_output = "output" in name or name.endswith(".file") or section == "output"
        if section in OWN_SECTIONS and name not in KEPT_FROM_OWN_SECTIONS:
            dropped_outputs += is_output and value not in ("", "false")
            continue
        if is_output:
            dropped_outputs += value not in ("", "false")
            continue
        if name in ACCLAB_OPTIONS or value == "":
            continue
        out += [f"--{name}", value]
    notes = []
    file_step = files.step_length_s if files.step_length_s is not None else 1.0
    if abs(file_step - config.step_length_s) > 1e-9:
        notes.append(f"step length {config.step_length_s:g} s (the scenario's {file_step:g} s)")
    if (
        files.options.get("seed") not in (None, "", str(seed))
        or files.options.get("random") == "true"
    ):
        given = "random" if files.options.get("random") == "true" else files.options.get("seed")
        notes.append(f"seed {seed} (the scenario's {given})")
    teleport = files.options.get("time-to-teleport")
    if teleport not in (None, "") and float(teleport) != config.time_to_teleport_s:
        notes.append(
            f"time-to-teleport {config.time_to_teleport_s:g} s (the scenario's {teleport} s)"
        )
    if files.options.get("mesosim") == "true":
        notes.append("microscopic model (the scenario asks for the mesoscopic one)")
    if dropped_outputs:
        notes.append(f"{dropped_outputs} output option(s) of the scenario off")
    return tuple(out), notes


def _type_classes(root: ET.Element) -> dict[str, str]:
    """vType (and vTypeDistribution: its first member's) id -> vClass in a routed file."""
    vclass = dict(_DEFAULT_TYPE_CLASSES)
    for vt in root.iter("vType"):
        vclass[vt.get("id", "")] = vt.get("vClass", "passenger")
    for dist in root.iter("vTypeDistribution"):
        members = [vt.get("vClass", "passenger") for vt in dist.iter("vType")]
        names = (dist.get("vTypes") or "").split()
        first = members[0] if members else vclass.get(names[0], "passenger") if names else None
        vclass[dist.get("id", "")] = first or "passenger"
    return vclass


def _route_of(veh: ET.Element) -> tuple[str, ...]:
    route = veh.find("route")
    if route is None:
        dist = veh.find("routeDistribution")
        chosen = list(dist.iter("route")) if dist is not None else []
        if not chosen:
            return ()
        last = int((dist.get("last") if dist is not None else None) or 0)
        route = chosen[min(last, len(chosen) - 1)]
    return tuple(route.get("edges", "").split())


def _vehicles(
    root: ET.Element,
    net: Any,
    refs: Mapping[str, str],
    labels: Mapping[str, tuple[str, ...]],
    begin_s: float,
    end_s: float,
    config: SumoConfig,
) -> tuple[list[Trip], Counter[str]]:
    """The routed vehicles acclab runs and, for ``vehicle_types="paper"``, why the others
    are left out (reason -> count; see the module docstring)."""
    vclass_of = _type_classes(root)
    closed = {e.getID() for e in net.getEdges() if not e.allows("passenger")}
    paper = config.vehicle_types == "paper"
    left_out: Counter[str] = Counter()
    trips: list[Trip] = []
    for veh in root.iter("vehicle"):
        veh_id = veh.get("id", "")
        vtype = veh.get("type", "DEFAULT_VEHTYPE")
        vclass = vclass_of.get(vtype, "passenger")
        try:
            depart_s = float(veh.get("depart", ""))
        except ValueError:
            left_out["with a non-numeric depart"] += paper
            continue  # triggered / containerTriggered: no scheduled time (SUMO numbers it)
        if not begin_s <= depart_s < end_s:
            continue
        if paper and vclass not in CAR_VCLASSES:
            left_out[f"vClass {vclass}"] += 1
            continue
        edges = _route_of(veh)
        if not edges:
            continue
        on_closed = bool(closed.intersection(edges))
        if paper and on_closed:
            left_out["on edges closed to passenger cars"] += 1
            continue
        edge_set = set(edges)
        label = next((k for k, r in labels.items() if edge_set.issuperset(r)), None)
        route_id = _label_of(veh_id, refs) or ""
        label = label or route_id or "other"
        if paper:
            trips.append(Trip(veh_id, depart_s, _clean_label(label), edges))
        else:
            equippable = vclass in config.equipped_vclasses and not on_closed
            trips.append(
                Trip(
                    veh_id,
                    depart_s,
                    _clean_label(label),
                    edges,
                    vtype,
                    vclass,
                    route_id,
                    equippable,
                )
            )
    trips.sort(key=lambda tr: (tr.depart_s, tr.veh_id))
    return trips, left_out


def build(config: SumoConfig, seed: int) -> Scenario:
    """The :class:`Scenario` of a ``.sumocfg`` for one seed (see the module docstring)."""
    path = Path(config.scenario).expanduser().resolve()
    with tempfile.TemporaryDirectory(prefix="acclab-sumocfg-") as tmp:
        tmp_dir = Path(tmp)
        files = read_sumocfg(path, tmp_dir)
        if files.net_file is None:
            raise ScenarioError(f"{path.name} has no net-file")
        try:
            net, edges, signals = load_net(files.net_file)
        except ScenarioError as exc:
            line = _sumo_error(["-n", str(files.net_file)], tmp_dir)
            if line is None:
                raise
            raise ScenarioError(f"SUMO cannot load the net of {path.name}: {line}") from exc
        for add in files.additional_files:
            if not add.exists():
                line = _sumo_error(["-n", str(files.net_file), "-a", str(add)], tmp_dir)
                raise ScenarioError(f"SUMO cannot load {path.name}: {line or f'{add} not found'}")
        own_types = config.vehicle_types == "scenario"
        adds = tuple(
            a
            for a in (
                sanitized_additional(f, config.cache_dir, drop_types=own_types)
                for f in files.additional_files
            )
            if a is not None
        )
        demand_in_adds = any(
            el.tag in DEMAND_TAGS
            for f in files.additional_files
            for el in _parse(f, "additional file").iter()
        )
        if not files.route_files and not demand_in_adds:
            raise ScenarioError(f"{path.name} has no route-files: no vehicles to run")
        meta = meta_file(path)
        labels, link_sets = read_meta(meta) if meta is not None else ({}, {})
        check_labels(labels, edges)
        routed = tmp_dir / "routes.rou.xml"
        _duarouter(files, config, seed, routed, tmp_dir)
        refs = route_references((*files.additional_files, *files.route_files))
        root = _parse(routed, "routed file")
        end_s = files.begin_s + config.duration_s
        trips, left_out = _vehicles(root, net, refs, labels, files.begin_s, end_s, config)
        routes_xml = routed.read_bytes() if own_types else None
    if not trips:
        raise ScenarioError(
            f"{path.name}: its routes give no vehicle departing between {files.begin_s:g} s and "
            f"{end_s:g} s (begin + duration_s {config.duration_s:g} s)"
        )
    if own_types:
        clash = sorted({vt.get("id", "") for vt in root.iter("vType")} & set(ACCLAB_VTYPES))
        if clash:
            raise ScenarioError(
                f"{path.name}: its vType {clash[0]!r} has the name of one of acclab's vTypes "
                f"({', '.join(ACCLAB_VTYPES)}); rename it in the scenario"
            )
        sumo_options, changes = scenario_sumo_options(files, config, seed)
    else:
        sumo_options, changes = (), _paper_changes(root, trips, left_out)
    return Scenario(
        name=config.scenario_name,
        net_file=files.net_file,
        trips=tuple(trips),
        signals=signals,
        edges=edges,
        link_sets=link_sets,
        additional_files=adds,
        begin_s=files.begin_s,
        routes_xml=routes_xml,
        sumo_options=sumo_options,
        changes=tuple(changes),
    )


def _paper_changes(root: ET.Element, trips: list[Trip], left_out: Counter[str]) -> list[str]:
    """What ``vehicle_types="paper"`` changes against the scenario, with counts."""
    notes = [f"{len(trips)} vehicle(s) run as the paper's car (acclab's vTypes, "
             "departLane best, departSpeed max, no stops)"]  # fmt: skip
    if left_out:
        parts = ", ".join(f"{n} {why}" for why, n in sorted(left_out.items()))
        notes.append(f"{sum(left_out.values())} vehicle(s) left out ({parts})")
    persons = sum(1 for el in root if el.tag in ("person", "personFlow", "container"))
    if persons:
        notes.append(f"{persons} person(s)/container(s) left out")
    return notes


# ----------------------------------------------------------------- platoon links "auto"


@dataclass(frozen=True)
class ApproachSaturation:
    """How saturated one signalized approach was in a run (from ``queue_lengths`` rows)."""

    tls: str
    approach: str
    uncleared_share: float  # share of the approach's cycles that did not clear
    mean_residual_veh: float  # mean halting vehicles at the end of the green
    max_halting_veh: float  # most halting vehicles in any cycle

    @property
    def key(self) -> tuple[float, float, float]:
        return (self.uncleared_share, self.mean_residual_veh, self.max_halting_veh)


def approach_saturation(rows: Iterable[Mapping[str, Any]]) -> list[ApproachSaturation]:
    """Per (signal, approach) saturation of ``queue_lengths`` rows (one row per cycle:
    ``tls``, ``approach``, ``clears``, ``residual_veh``, ``max_halting_veh``), pooled over
    the runs given (e.g. the 0 % runs of every seed). Sorted most saturated first, then by
    signal and approach id."""
    acc: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in rows:
        acc.setdefault((str(r["tls"]), str(r["approach"])), []).append(r)
    out = []
    for (tls, approach), rs in acc.items():
        n = len(rs)
        out.append(
            ApproachSaturation(
                tls=tls,
                approach=approach,
                uncleared_share=sum(1 for r in rs if not r["clears"]) / n,
                mean_residual_veh=sum(float(r["residual_veh"] or 0) for r in rs) / n,
                max_halting_veh=max(float(r["max_halting_veh"] or 0) for r in rs),
            )
        )
    out.sort(key=lambda a: (tuple(-x for x in a.key), a.tls, a.approach))
    return out


def select_platoon_links(
    rows: Iterable[Mapping[str, Any]], n_signals: int = 1, min_uncleared_share: float = 0.0
) -> tuple[str, ...]:
    """The approach edges of the ``n_signals`` most saturated signals: the paper's rule,
    "platoon at the bottleneck", for ``platoon_links = "auto"``.

    ``rows`` are ``queue_lengths.sql`` rows of the 0 % run(s) (``tls``, ``approach``,
    ``clears``, ``residual_veh``, ``max_halting_veh``; a pyarrow table's ``to_pylist()``).
    A signal's saturation is that of its worst approach, ranked by the share of cycles that
    did not clear, then the mean residual queue, then the maximum halting count (ties: signal
    id). Of each chosen signal, the approaches whose uncleared share exceeds
    ``min_uncleared_share`` are returned (the saturated ones: an approach that clears every
    cycle gains nothing from platoons); when none does, its single worst approach. Signals
    whose worst approach never queued (max halting 0) are not chosen. Sorted edge ids.
    """
    sats = approach_saturation(rows)
    by_tls: dict[str, list[ApproachSaturation]] = {}
    for a in sats:
        by_tls.setdefault(a.tls, []).append(a)  # each list most saturated first
    ranked = sorted(by_tls.items(), key=lambda kv: (tuple(-x for x in kv[1][0].key), kv[0]))
    chosen: set[str] = set()
    for _tls, approaches in ranked[:n_signals]:
        worst = approaches[0]
        if worst.max_halting_veh <= 0:
            continue
        saturated = [a.approach for a in approaches if a.uncleared_share > min_uncleared_share]
        chosen.update(saturated or [worst.approach])
    return tuple(sorted(chosen))
