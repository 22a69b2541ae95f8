"""The one event-log contract every simulator writes (DESIGN.md, "Event-log contract").

Every simulator returns a :class:`SimulationResult` whose tables follow these Arrow
schemas, so the same SQL runs over micro, macro and SUMO output. Units are SI:
seconds, metres, m/s, m/s^2, vehicles per metre, vehicles per second.

``veh_id`` and ``leader_id`` are int32 for every simulator, so that a store holding micro,
macro and SUMO batches keeps one integer type (the catalog reads the batches with
``union_by_name``, which would turn a mixed column into VARCHAR and sort '10' before '2').
SUMO numbers its vehicles by their index in the scenario's trip list and keeps SUMO's own
vehicle id in the ``depart`` event (``sumo_id=...`` in ``detail``, docs/sumo.md).

Columns beyond DESIGN.md, each documented here:
- ``events.vtype``: the class of the vehicle at the event (ordinary/acc/cacc), so that
  discharge headways can be broken down by vehicle type without the steps log (which
  a run may choose not to write).
- ``runs.replicate``: index of the run inside its batch (ordering number).
- ``runs.dt_s``, ``runs.duration_s``: step length and simulated duration.
- ``runs.count_window_start_s``, ``runs.count_window_s``: the counting window the
  throughput query uses (crossings with start <= t < start + window).

``events.detail`` is ``key=value;key=value``; a value holding ``%``, ``;`` or ``=`` has them
percent-encoded (``%25``, ``%3B``, ``%3D``), so splitting at ``;`` and the first ``=`` is
always right. SUMO's ``depart`` detail: ``route``, ``class``, ``scheduled_s``, ``sumo_id``,
``vtype_id`` (the scenario's vType id), ``vclass``, ``route_id`` (empty for trips and inline
routes), ``from``, ``to`` (first and last edge of the route), ``length_m`` (docs/sumo.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pyarrow as pa

# The closed vocabularies of the tables: exactly the values the simulators write (checked
# both ways by tests/simulators/test_vocabulary.py).
# steps.vtype / events.vtype: the vehicle's class (micro: its pattern letter; SUMO: its
# draw, never the SUMO type id, which changes for platoon followers; macro writes none).
VTYPES = ("ordinary", "acc", "cacc")
# events.kind. micro and macro: detector, signal. SUMO: all of them (platoon_* from the
# platoon manager, emergency_* and the teleport details from SUMO's warning log,
# sumo_statistics from its --statistic-output, queue from lane halting counts). The
# controller view (SUMO only, simulators/sumo/controller.py; micro and macro write none)
# and the edge exits, their ``detail`` in the usual ``key=value;key=value`` form (a value
# holding ``%``, ``;``, ``=`` or, inside a comma list, ``,`` is percent-encoded):
# - detector_config: one per detector at the run's start; source = detector id; detail
#   ``device=<tls>;channel=<int>;phase=<int>;function=<stop_bar_presence|advance_count|
#   stop_bar_count>;lane=<lane>;distance_m=<setback of the detector's downstream end>``.
# - detector_on / detector_off: a vehicle's front enters / rear leaves a detector (SUMO's
#   continuous passing times); source = detector id; veh_id, vtype, v = speed; no detail.
# - phase_config: one per signal group at the start; source = tls; detail
#   ``phase=<int>;links=<link indices, comma list>;lanes=<incoming lanes, comma list>``.
# - phase: a signal group changes state; source = tls; detail
#   ``phase=<int>;state=<green|yellow|red_clearance|red>``.
# - phase_end: an actuated green ends; source = tls; detail
#   ``phase=<int>;reason=<gap_out|max_out>`` (force_off is never written by SUMO runs).
# - edge_exit: a vehicle left an edge; t = SUMO's exit time; source = edge; veh_id, vtype.
# An imported controller log (simulator ``hires``, pipeline/ingest/hires.py, docs/atspm.md)
# writes detector_config (detail as above, plus ``label=<its configuration's Function>``),
# detector_on / detector_off (source = the detector channel; no vehicle), phase, phase_end
# (also ``reason=force_off``) and, for every other Indiana event code:
# - controller: source = device; detail ``event_id=<int>;parameter=<int>``. That kind is
#   the importer's alone (no simulator writes it), so it is declared beside the importer
#   (pipeline.ingest.hires.IMPORTED_EVENT_KINDS), not in this tuple of what simulators write.
EVENT_KINDS = (
    "detector",
    "signal",
    "platoon_join",
    "platoon_leave",
    "platoon_split",
    "platoon_leader_change",
    "depart",
    "arrive",
    "teleport",
    "collision",
    "emergency_braking",
    "emergency_stop",
    "queue",
    "sumo_statistics",
    "detector_config",
    "detector_on",
    "detector_off",
    "phase_config",
    "phase",
    "phase_end",
    "edge_exit",
)
# steps.platoon_role: SUMO's platoon manager only (null elsewhere, and for non-CACC cars).
PLATOON_ROLES = ("standalone", "leader", "follower")

_DICT_STR = pa.dictionary(pa.int8(), pa.string())  # a handful of values (vtype, cf_mode)
_DICT_WIDE = pa.dictionary(pa.int32(), pa.string())  # edges and lanes of a SUMO network


def steps_schema() -> pa.Schema:
    """One row per vehicle per recorded step.

    Two position columns, never both filled: ``x`` is the position along the corridor in
    metres (micro and macro: the coordinate of the first signal is 0, upstream negative);
    ``odometer_m`` is the distance the vehicle has driven since it entered the network
    (SUMO's ``vehicle.getDistance``), which is not a corridor coordinate (vehicles of
    different routes, or entering from a cross street, share no origin). SUMO writes
    ``x`` = null, micro and macro write ``odometer_m`` = null.

    ``run_id`` is dictionary-encoded here (it repeats for every row of a run: building it as
    plain strings costs more than simulating); Parquet and the catalog see a string.
    """
    return pa.schema(
        [
            pa.field("run_id", pa.dictionary(pa.int32(), pa.string()), nullable=False),
            pa.field("t", pa.float64(), nullable=False),
            pa.field("veh_id", pa.int32(), nullable=False),
            pa.field("vtype", _DICT_STR, nullable=False),
            pa.field("edge", _DICT_WIDE),
            pa.field("lane", _DICT_WIDE),
            pa.field("x", pa.float64()),
            pa.field("odometer_m", pa.float64()),
            pa.field("v", pa.float64()),
            pa.field("a", pa.float64()),
            pa.field("gap", pa.float64()),
            pa.field("leader_id", pa.int32()),
            pa.field("cf_mode", _DICT_STR),
            pa.field("platoon_id", pa.int32()),
            pa.field("platoon_role", _DICT_STR),
        ]
    )


def events_schema() -> pa.Schema:
    """One row per thing that happened."""
    return pa.schema(
        [
            pa.field("run_id", pa.string(), nullable=False),
            pa.field("t", pa.float64(), nullable=False),
            pa.field("kind", pa.string(), nullable=False),
            pa.field("source", pa.string()),
            pa.field("veh_id", pa.int32()),
            pa.field("vtype", pa.string()),
            pa.field("v", pa.float64()),
            pa.field("gap", pa.float64()),
            pa.field("detail", pa.string()),
        ]
    )


LINKS_SCHEMA = pa.schema(
    [
        pa.field("run_id", pa.string(), nullable=False),
        pa.field("t", pa.float64(), nullable=False),
        pa.field("link", pa.int32(), nullable=False),
        pa.field("x", pa.float64(), nullable=False),
        pa.field("rho", pa.float64(), nullable=False),
        pa.field("V", pa.float64(), nullable=False),
        pa.field("f", pa.float64(), nullable=False),
    ]
)

# What a simulator knows about each of its runs. The pipeline adds batch_id (the identity:
# config, code, engine, inputs), case_id (the same without the seed: runs that may be
# aggregated together), sweep_id, created_at, code_version and warnings (e.g. a step too
# coarse for the models; config_json stays the canonical config) when it stores the batch.
SIM_RUNS_SCHEMA = pa.schema(
    [
        pa.field("run_id", pa.string(), nullable=False),
        pa.field("simulator", pa.string(), nullable=False),
        pa.field("scenario", pa.string()),
        pa.field("experiment", pa.string()),
        pa.field("model", pa.string()),
        pa.field("a_max", pa.float64()),
        pa.field("kind", pa.string()),
        pa.field("share", pa.float64()),
        pa.field("placement", pa.string()),
        pa.field("pattern", pa.string()),
        pa.field("seed", pa.int64()),
        pa.field("replicate", pa.int32()),
        pa.field("dt_s", pa.float64()),
        pa.field("duration_s", pa.float64()),
        pa.field("count_window_start_s", pa.float64()),
        pa.field("count_window_s", pa.float64()),
        pa.field("config_json", pa.string(), nullable=False),
    ]
)

RUNS_SCHEMA = pa.schema(
    [
        pa.field("run_id", pa.string(), nullable=False),
        pa.field("batch_id", pa.string(), nullable=False),
        pa.field("case_id", pa.string(), nullable=False),
        pa.field("sweep_id", pa.string()),
        *[f for f in SIM_RUNS_SCHEMA if f.name != "run_id"],
        pa.field("created_at", pa.string(), nullable=False),
        pa.field("code_version", pa.string(), nullable=False),
        pa.field("warnings", pa.string()),
    ]
)


@dataclass(frozen=True)
class SimulationResult:
    """What a simulator returns: Arrow tables in the schemas above, nothing else.

    ``links`` is only produced by the macroscopic model; other simulators leave it None.
    ``warnings`` are one line each: what the simulator changed against its input or found
    not to work as asked (SUMO: a user's scenario it modified, CACC runs in which no
    platoon can form); the pipeline stores them with the batch (``runs.warnings``).
    """

    runs: pa.Table
    steps: pa.Table
    events: pa.Table
    links: pa.Table | None = None
    extra: dict[str, str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def tables(self) -> dict[str, pa.Table]:
        out = {"runs": self.runs, "steps": self.steps, "events": self.events}
        if self.links is not None:
            out["links"] = self.links
        return out
