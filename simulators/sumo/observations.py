"""The run's hook for the controller view and the edge exits (:mod:`simulators.sumo.controller`).

Three calls from the run: :meth:`ControllerView.plan` before SUMO starts (writes the
detector file into the run's temporary directory, gives SUMO's extra options),
:meth:`ControllerView.start` right after it started (``detector_config`` and
``phase_config`` events at the start time, read from libsumo once per signal), and
:meth:`ControllerView.finish` after it closed (``detector_on``/``detector_off`` from the
instant loops' output, ``phase``/``phase_end`` from the run's own ``signal`` events,
``edge_exit`` from the vehroute output). Nothing happens per step.

Config: ``controller_view`` (detectors, phases; default on), ``edge_exits`` (default on),
``advance_detector_setback_m`` (120 m, about ATSPM's 400 ft advance counts),
``stop_bar_detector_length_m`` (12 m, about a 40 ft stop-bar presence zone).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simulators.sumo import controller as ctl
from simulators.sumo.config import SumoConfig

# log.add(t, kind, source, veh, vtype, v, gap, detail) of the run's event buffer
AddEvent = Callable[
    [float, str, str | None, str | None, str | None, float | None, float | None, str | None], int
]


@dataclass
class ControllerView:
    """What one run records for the controller view and the edge exits (see module)."""

    controller: bool
    edge_exits: bool
    specs: list[ctl.DetectorSpec]
    loops_out: Path
    vehroute_out: Path
    additional: tuple[Path, ...]
    sumo_args: tuple[str, ...]
    start_t: float = 0.0  # the run's clock starts at 0 (SUMO's at begin_s)
    dt_s: float = 0.1
    begin_s: float = 0.0
    count_out: Path | None = None
    groups: dict[str, tuple[ctl.SignalGroup, ...]] = field(default_factory=dict)
    programs: dict[str, tuple[ctl.ProgramPhase, ...]] = field(default_factory=dict)
    actuated: dict[str, bool] = field(default_factory=dict)

    @classmethod
    def plan(
        cls,
        config: SumoConfig,
        signals: Sequence[tuple[str, Sequence[tuple[str, float]]]],
        tmp_dir: Path,
        stop_bar_setback_m: float,
        count_out: Path,
        begin_s: float = 0.0,
    ) -> ControllerView:
        """Detector layout and SUMO options; writes the detector file into ``tmp_dir``.
        ``count_out`` is the output of the run's stop-bar count loops (the presence zones'
        downstream ends); ``begin_s`` is SUMO's clock at the run's start (event times are
        seconds after it)."""
        loops_out = tmp_dir / "controller_loops.out.parquet"
        vehroute_out = tmp_dir / "vehroutes.xml"
        specs: list[ctl.DetectorSpec] = []
        additional: tuple[Path, ...] = ()
        if config.controller_view:
            specs = ctl.detector_specs(
                signals,
                config.advance_detector_setback_m,
                config.stop_bar_detector_length_m,
                stop_bar_setback_m,
            )
            add = tmp_dir / "controller.add.xml"
            add.write_text(ctl.detector_xml(specs, loops_out))
            additional = (add,)
        args: tuple[str, ...] = ()
        if config.edge_exits:
            args = (
                "--vehroute-output",
                str(vehroute_out),
                "--vehroute-output.exit-times",
                "true",
                "--vehroute-output.last-route",
                "true",
            )
        return cls(
            config.controller_view,
            config.edge_exits,
            specs,
            loops_out,
            vehroute_out,
            additional,
            args,
            dt_s=config.step_length_s,
            begin_s=begin_s,
            count_out=count_out,
        )

    def start(self, L: Any, add: AddEvent) -> None:
        """Read every signal's program and links; write ``phase_config`` and
        ``detector_config`` at the start time."""
        if not self.controller:
            return
        link_lanes: dict[str, list[list[str]]] = {}
        for tls in sorted(L.trafficlight.getIDList()):
            program_id = L.trafficlight.getProgram(tls)
            logic = next(
                (
                    lg
                    for lg in L.trafficlight.getAllProgramLogics(tls)
                    if lg.programID == program_id
                ),
                None,
            )
            if logic is None:
                continue
            phases = tuple(
                ctl.ProgramPhase(p.state, p.duration, p.minDur, p.maxDur) for p in logic.phases
            )
            lanes = [
                sorted({c[0] for c in links}) for links in L.trafficlight.getControlledLinks(tls)
            ]
            link_lanes[tls] = lanes
            self.programs[tls] = phases
            self.actuated[tls] = _type_name(logic.type) in ctl.ACTUATED_TYPES
            self.groups[tls] = ctl.signal_groups([p.state for p in phases], lanes)
            for g in self.groups[tls]:
                add(
                    self.start_t,
                    "phase_config",
                    tls,
                    None,
                    None,
                    None,
                    None,
                    ctl.phase_config_detail(g),
                )
        chans = ctl.channels(self.specs)
        for d in sorted(self.specs, key=lambda d: (d.device, chans[d.det_id])):
            phase = ctl.lane_phase(
                d.lane, self.groups.get(d.device, ()), link_lanes.get(d.device, [])
            )
            detail = ctl.detector_config_detail(d, chans[d.det_id], phase)
            add(self.start_t, "detector_config", d.det_id, None, None, None, None, detail)

    def finish(self, add: AddEvent, cols: dict[str, list[Any]], classes: dict[str, str]) -> None:
        """After the run: detector on/off, phase and phase_end, edge exits."""
        if self.controller:
            self._phases(add, cols)
            if self.loops_out.exists():
                passes = ctl.parse_instant_loops(self.loops_out)
                if self.count_out is not None and self.count_out.exists():
                    passes += ctl.parse_instant_loops(self.count_out)
                for a in ctl.actuations(passes, self.specs):
                    cls, on_t, off_t = classes.get(a.veh), self._t(a.on_t), self._t(a.off_t)
                    add(on_t, "detector_on", a.det_id, a.veh, cls, a.on_speed_m_s, None, None)
                    add(off_t, "detector_off", a.det_id, a.veh, cls, a.off_speed_m_s, None, None)
        if self.edge_exits and self.vehroute_out.exists():
            for e in ctl.parse_vehroute(self.vehroute_out):
                cls = classes.get(e.veh)
                add(self._t(e.t), "edge_exit", e.edge, e.veh, cls, None, None, None)

    def _t(self, sumo_s: float) -> float:
        """SUMO's clock as the run's (seconds after ``begin_s``)."""
        return round(sumo_s - self.begin_s, 6) if self.begin_s else sumo_s

    def _phases(self, add: AddEvent, cols: dict[str, list[Any]]) -> None:
        """``phase``/``phase_end`` from the ``signal`` events already in the log."""
        changes: dict[str, list[ctl.SignalChange]] = {}
        for t, kind, source, detail in zip(
            cols["t"], cols["kind"], cols["source"], cols["detail"], strict=True
        ):
            if kind == "signal":
                parts = dict(p.split("=", 1) for p in detail.split(";")[:2])
                changes.setdefault(source, []).append(
                    ctl.SignalChange(t, int(parts["phase"]), parts["state"])
                )
        for tls in sorted(changes):
            events = ctl.phase_events(
                changes[tls],
                self.groups.get(tls, ()),
                self.programs.get(tls, ()),
                self.actuated.get(tls, False),
                self.dt_s / 2,
            )
            for ev in events:
                add(ev.t, ev.kind, tls, None, None, None, None, ev.detail())


def _type_name(tl_type: object) -> str:
    """SUMO's tlLogic type as its XML name (libsumo gives an int: 0 static, 3 actuated,
    4 NEMA, 5 delay_based, SUMO's TrafficLightType order)."""
    names = {0: "static", 1: "rail_signal", 2: "rail_crossing", 3: "actuated", 4: "NEMA",
             5: "delay_based"}  # fmt: skip
    if isinstance(tl_type, int):
        return names.get(tl_type, str(tl_type))
    return str(tl_type)
