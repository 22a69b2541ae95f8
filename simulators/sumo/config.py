"""The validated, frozen configuration of one SUMO run (or a batch of replicates).

Choices recorded here (each one is a field so that a user can take the other reading):

- ``car_follow_model``: SUMO's ``IDM`` (delta 4) by default. The paper's authors ran a
  patched SUMO 0.30 with their own IIDM, which SUMO 1.28 does not have. ``EIDM`` with its
  extras (reaction time, estimation errors, jerk limit) switched off is SUMO's closest
  Improved IDM; ``IDM`` is kept as the default because it has no hidden driver extras,
  it is what the measurements on the authors' network in pipeline/errata.md used, and it is faster
  (docs/sumo.md reports the measured difference).
- ``network``: for an external scenario directory, ``"authors"`` runs its network as given;
  ``"repaired"`` runs the variant that :mod:`simulators.sumo.repair` builds from it at run
  time with a netconvert overlay (North Bethesda: a left-turn pocket on Towne Rd's one-lane
  westbound approach, whose shared lane blocked the through traffic, spilled back and caused
  nearly all teleports: 69 per hour before, 2 after; plus a second straight lane at
  Montrose Pkwy & Towne Rd and a missing lane connection on E Jefferson, REPAIR_VERSION 3).
  It changes the geometry, so the authors' network stays the default and both are offered;
  the arterial has no variant. Both variants run the routes jtrrouter draws on the authors'
  network (the same demand); runs of the repaired one are named ``<directory>-repaired``.
- ``signals``: ``"fixed"`` (default) runs the network's fixed-time programs, as the paper
  did; ``"actuated"`` loads the scenario directory's ``actuated_signals_cfg.xml`` (the
  authors' actuation table) as SUMO actuated programs (:mod:`simulators.sumo.actuated`
  records how the table is read); ``actuated_max_gap_from`` picks which of the table's two
  per-intersection numbers is SUMO's ``max-gap``: ``"extension"`` (default) or ``"gap"``.
- ``equipped_model``: ``"paper_idm"`` (default) drives the equipped vehicles with
  ``car_follow_model`` and the paper's ACC/CACC time gaps, as the paper did.
  ``"sumo_acc_cacc"`` gives them SUMO's field-calibrated models instead (Milanés &
  Shladover 2014/2015, Xiao, Wang & van Arem 2017): vType ``acc`` carFollowModel ``ACC``,
  ``cacc`` and ``cacc_follower`` carFollowModel ``CACC`` (tau = the ACC / follower time
  gap; behind a leader that is not CACC the CACC model falls back to its ACC law with
  ``tauCACCToACC`` = the ACC time gap). The controller gains keep SUMO's defaults (docs:
  sumo.dlr.de Car-Following-Models/ACC and /CACC); ordinary vehicles keep
  ``car_follow_model``. ``runs.model`` is then ``IDM+ACC/CACC``.
- Vehicle types follow the paper: accel 1.5 m/s^2, decel 2 m/s^2, length 5 m, sigma 0,
  speedDev 0; tau/minGap 2.05 s/4 m (ordinary), 1.1 s/3 m (ACC, and CACC leaders and
  standalone CACC), 0.8 s/3 m (CACC platoon followers).
- Equipped vehicles: a per-vehicle uniform draw ``u`` from ``(seed, vehicle id)``; a vehicle
  is equipped iff ``u < share``. The demand (ids, depart times, places, routes) depends on
  ``seed`` only, so 25 % equipped is a subset of 50 % for the same seed (the paper: "the rates
  and locations at which cars were generated were identical in all scenarios").
- ``relay_braking_m_s2`` = 0: the explicit braking relay (the authors' ``slowDown`` of the
  followers when the platoon leader brakes) is off by default. Followers still respond to
  braking ahead through their car-following model, with the follower tau/minGap. Measured
  on the North Bethesda network, 1 h, 50 % CACC, extra links, seed 1: relay off 0
  collisions; relay at 0.5 m/s^2 20 collisions (23 with the relayed braking capped at
  decel); on the generated arterial none either way. Set it > 0 to relay braking beyond
  that threshold.
- ``cache_dir`` (where built networks are cached) is excluded from the canonical JSON: it
  does not change results, so it must not change the run id.
- ``queue_every_s`` (1 s; 0 = off): every so often the number of halting vehicles (SUMO's
  ``lane.getLastStepHaltingNumber``: speed below 0.1 m/s) on each approach lane of every
  signal is written as a ``queue`` event, the input of ``queue_lengths.sql``. It costs a
  few dozen libsumo calls per sample instead of reading every vehicle (the steps log).
- ``platoon_links``: ``"base"`` are the paper's "P" links (approach to and departure from
  the bottleneck), ``"extra"`` adds the "(P)" links approaching the intersections after
  the split, ``"none"`` disables platooning, or an explicit edge list. ``"auto"`` means
  "the approaches to the most saturated signals, chosen from the 0 % run's queue table"
  (:func:`simulators.sumo.sumocfg.select_platoon_links`); since a simulator is a pure
  function of its config, the choice is made before the run (a pipeline step) and the CACC
  configs carry the explicit edge list. A config with ``"auto"`` is therefore valid only
  where no platoon forms (ACC runs, share 0), where it behaves as ``"none"``.
- ``controller_view`` (default on): what a field signal controller logs, from SUMO's own
  outputs parsed after the run (:mod:`simulators.sumo.controller`): ``detector_config`` and
  ``phase_config`` at the start, ``phase`` per signal group, ``phase_end`` (actuated
  programs), ``detector_on``/``detector_off`` of a stop-bar presence zone
  (``stop_bar_detector_length_m``, 12 m: about a 40 ft US presence zone, ending where the
  stop-bar count loop is) and of an advance loop ``advance_detector_setback_m`` (120 m:
  about the 400 ft of ATSPM's advance counts; at the lane's start on shorter lanes) before
  the stop line of every lane entering a signal. ``edge_exits`` (default on): one
  ``edge_exit`` event per vehicle and edge from SUMO's vehroute output with exit times.
  Both off give the bare run of the benchmark.
- ``scenario`` may be a SUMO ``.sumocfg`` file (:mod:`simulators.sumo.sumocfg`). Its time
  settings win unless the user sets the field: ``duration_s`` (the demand period, seconds
  after the file's ``begin``: vehicles scheduled later are dropped) defaults to the file's
  ``end - begin``, and ``max_time_s`` (seconds after ``begin``) to ``duration_s + 7200``
  (the arterial's 1 h demand + 2 h to empty); a file without ``end`` keeps the defaults
  (3600 s, 10800 s). The file's ``step-length`` is not used: ``step_length_s`` stays 0.1 s
  (the paper's, which the controllers need) unless set; the run reports the difference.
- ``vehicle_types`` (a ``.sumocfg`` only): ``"scenario"`` (default) runs every vehicle of
  the scenario with its own vType, vClass, depart attributes and stops, and the file's own
  SUMO options; ``"paper"`` replaces every car by the paper's car with the paper's SUMO
  options and leaves the other vehicle classes out (the reading before this field). The
  generated arterial and scenario directories always run the paper's cars.
- ``equipped_vclasses`` (``vehicle_types="scenario"``): the vClasses that may be equipped
  (``passenger``, ``private``, ``evehicle``); an equipped vehicle becomes acclab's ``acc`` /
  ``cacc`` vType (vClass passenger), so vehicles on edges closed to passenger cars stay as
  they are.
- ``platoon_links``: an edge id given as a number (``--set platoon_links=85``) is the edge
  of that name (edge ids are strings).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from eventlog.identity import FrozenConfig, engine_version
from simulators.sumo.errors import ScenarioError
from simulators.sumo.inputs import is_sumocfg_path, scenario_input_files
from simulators.sumo.sumocfg_options import sumocfg_times

DEFAULT_CACHE_DIR = Path("~/.cache/acclab/sumo")


class VehicleTypeParams(FrozenConfig):
    """Car-following parameters of one vehicle class (SUMO vType attributes)."""

    tau_s: float = Field(gt=0)
    min_gap_m: float = Field(ge=0)


class ArterialConfig(FrozenConfig):
    """Parameters of the generated 7-signal arterial (see ``simulators.sumo.arterial``).

    Signal plans are fixed-time, all with the same cycle: main-road green, yellow, all-red,
    cross-street green (the rest of the cycle), yellow, all-red. ``main_green_s`` lists the
    main-road green of the 7 intersections in the order J1, J2, J3, J4A, J5A, J4B, J5B; J2 is
    the bottleneck (short main green, heavy cross street).

    ``jam_spacing_m`` sizes the bottleneck approach: its 2 lanes hold
    ``bottleneck_storage_veh`` standing vehicles at this front-to-front spacing. 13.5 m is
    what SUMO's IDM gives for ordinary vehicles waiting at a red light (measured; IDM
    approaches the 4 m minGap only asymptotically, so the nominal 5 + 4 m is never reached
    within a cycle).
    """

    cycle_s: float = Field(default=90.0, gt=0)
    main_green_s: tuple[float, float, float, float, float, float, float] = (
        50.0,
        34.0,
        55.0,
        50.0,
        50.0,
        50.0,
        50.0,
    )
    yellow_s: float = Field(default=3.0, ge=0)
    all_red_s: float = Field(default=2.0, ge=0)
    offsets_s: tuple[float, float, float, float, float, float, float] = (0.0,) * 7
    main_demand_veh_h: float = Field(default=1000.0, ge=0)
    route_a_fraction: float = Field(default=0.35, ge=0, le=1)
    cross_demand_veh_h: float = Field(default=300.0, ge=0)
    bottleneck_cross_demand_veh_h: float = Field(default=450.0, ge=0)
    speed_limit_m_s: float = Field(default=13.89, gt=0)
    bottleneck_storage_veh: int = Field(default=36, gt=1)
    jam_spacing_m: float = Field(default=13.5, gt=0)

    @model_validator(mode="after")
    def _greens_fit(self) -> ArterialConfig:
        lost_s = 2 * (self.yellow_s + self.all_red_s)
        for g in self.main_green_s:
            if g <= 0 or g + lost_s >= self.cycle_s:
                raise ValueError(
                    f"main green {g} s leaves no cross green in a {self.cycle_s} s cycle"
                )
        return self


class SumoConfig(FrozenConfig):
    """One SUMO experiment: scenario, vehicle mix, platoon manager and recording."""

    scenario: Literal["arterial"] | Path = "arterial"
    share: float = Field(default=0.0, ge=0, le=1)
    kind: Literal["acc", "cacc"] = "acc"
    platoon_links: Literal["base", "extra", "none", "auto"] | tuple[str, ...] = "base"
    seed: int = 1
    replicates: int = Field(default=1, ge=1)
    duration_s: float = Field(default=3600.0, gt=0)
    max_time_s: float = Field(default=10800.0, gt=0)
    step_length_s: float = Field(default=0.1, gt=0)
    record_every_s: float = Field(default=1.0, ge=0)
    queue_every_s: float = Field(default=1.0, ge=0)
    manager_period_steps: int = Field(default=10, ge=1)
    join_range_m: float = Field(default=70.0, gt=0)
    relay_braking_m_s2: float = Field(default=0.0, ge=0)
    car_follow_model: Literal["IDM", "EIDM"] = "IDM"
    equipped_model: Literal["paper_idm", "sumo_acc_cacc"] = "paper_idm"
    vehicle_types: Literal["scenario", "paper"] = "scenario"
    equipped_vclasses: tuple[str, ...] = ("passenger", "private", "evehicle")
    idm_delta: float = Field(default=4.0, gt=0)
    accel_m_s2: float = Field(default=1.5, gt=0)
    decel_m_s2: float = Field(default=2.0, gt=0)
    length_m: float = Field(default=5.0, gt=0)
    ordinary: VehicleTypeParams = VehicleTypeParams(tau_s=2.05, min_gap_m=4.0)
    acc: VehicleTypeParams = VehicleTypeParams(tau_s=1.1, min_gap_m=3.0)
    follower: VehicleTypeParams = VehicleTypeParams(tau_s=0.8, min_gap_m=3.0)
    demand_scale: float = Field(default=1.0, gt=0)
    time_to_teleport_s: float = Field(default=300.0)
    network: Literal["authors", "repaired"] = "authors"
    signals: Literal["fixed", "actuated"] = "fixed"
    actuated_max_gap_from: Literal["extension", "gap"] = "extension"
    arterial: ArterialConfig = ArterialConfig()
    controller_view: bool = True
    advance_detector_setback_m: float = Field(default=120.0, gt=0)
    stop_bar_detector_length_m: float = Field(default=12.0, ge=0)
    edge_exits: bool = True
    cache_dir: Path = Field(default=DEFAULT_CACHE_DIR, exclude=True)

    @field_validator("scenario", mode="before")
    @classmethod
    def _scenario(cls, v: object) -> object:
        if isinstance(v, str) and v != "arterial":
            return Path(v)
        return v

    @field_validator("platoon_links", mode="before")
    @classmethod
    def _links(cls, v: object) -> object:
        """Edge ids are strings: a number (``--set platoon_links=85`` reads 85 as JSON) is
        the edge of that name, and so is each number of a list."""
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return (_edge_text(v),)
        if isinstance(v, (list, tuple)):
            return tuple(_edge_text(e) if isinstance(e, (int, float)) else e for e in v)
        return v

    @field_validator("equipped_vclasses", mode="before")
    @classmethod
    def _vclasses(cls, v: object) -> object:
        if isinstance(v, str):
            return tuple(c.strip() for c in v.replace(",", " ").split() if c.strip())
        if isinstance(v, list):
            return tuple(v)
        return v

    @model_validator(mode="before")
    @classmethod
    def _sumocfg_times(cls, data: object) -> object:
        """Fill ``duration_s``/``max_time_s`` from a ``.sumocfg``'s ``begin``/``end`` unless
        given: the demand period is ``end - begin`` (seconds after ``begin``)."""
        if not isinstance(data, dict):
            return data
        scenario = data.get("scenario")
        if not isinstance(scenario, (str, Path)) or not str(scenario).endswith(".sumocfg"):
            return data
        if "duration_s" in data and "max_time_s" in data:
            return data
        begin_s, end_s = sumocfg_times(Path(scenario).expanduser())
        if end_s is None:  # no end, or an unreadable file (build_scenario reports it)
            return data
        out = dict(data)
        out.setdefault("duration_s", max(end_s - begin_s, 1.0))
        out.setdefault("max_time_s", float(out["duration_s"]) + 7200.0)
        return out

    @model_validator(mode="after")
    def _times(self) -> SumoConfig:
        if self.max_time_s < self.duration_s:
            raise ValueError("max_time_s must be >= duration_s")
        for name in ("record_every_s", "queue_every_s"):
            every_s = getattr(self, name)
            if every_s > 0:
                ratio = every_s / self.step_length_s
                if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
                    raise ValueError(f"{name} must be a multiple of step_length_s")
        if self.network == "repaired" and (
            self.scenario == "arterial" or str(self.scenario).endswith(".sumocfg")
        ):
            raise ValueError("network 'repaired' needs an external scenario directory")
        if self.signals == "actuated" and (
            self.scenario == "arterial" or str(self.scenario).endswith(".sumocfg")
        ):
            raise ValueError("signals 'actuated' needs an external scenario directory")
        if self.platoon_links == "auto" and self.kind == "cacc" and self.share > 0:
            raise ValueError(
                "platoon_links 'auto' must be resolved to an edge list before a CACC run "
                "(simulators.sumo.sumocfg.select_platoon_links on the 0 % run's queue_lengths)"
            )
        return self

    # -- identity (eventlog.identity.FrozenConfig): SUMO version and scenario content ----

    def engine_version(self) -> str:
        """The SUMO release that runs the config (eclipse-sumo and libsumo wheels)."""
        return engine_version("sumo")

    def input_files(self) -> list[Path]:
        """Every file an external scenario reads (a directory's net, flows, turns and
        ``acclab.json``; a ``.sumocfg`` with its net, route and additional files): their
        content, not their path, enters the identity. None for the generated arterial."""
        if self.scenario == "arterial":
            return []
        try:
            return scenario_input_files(self.scenario, self.signals)
        except ScenarioError:
            return []  # the scenario builder reports the broken scenario when it runs

    def identity_config(self) -> dict:
        """The config with an external scenario's path replaced by its directory name: its
        content enters the identity through :meth:`input_files`, so the same files in
        another place are the same experiment and a changed file is a new one."""
        body = self.model_dump(mode="json")
        if self.scenario != "arterial":
            body["scenario"] = f"external:{self.scenario_name}"
        return body

    @property
    def scenario_name(self) -> str:
        """ "arterial", the scenario directory's name, or ``<directory>-<file stem>`` of a
        ``.sumocfg`` (two files called ``run.sumocfg`` in different directories get
        different names; their content tells them apart in the identity)."""
        if self.scenario == "arterial":
            return "arterial"
        path = Path(self.scenario).expanduser()
        if is_sumocfg_path(path):
            parent = path.resolve().parent.name or "root"
            return f"{parent}-{path.name.removesuffix('.sumocfg')}"
        return path.name


def _edge_text(v: int | float) -> str:
    """An edge id typed as a number: its text (``85``, ``-12``, ``3.5``)."""
    return str(int(v)) if float(v).is_integer() else repr(float(v))
