"""The closed vocabularies of simulators/schema.py: the tuples are exactly what is written.

Two checks each: the tuple against a hand-written list (so a silent edit of the tuple
fails), and every value tiny micro, macro and SUMO runs write against the tuple. The SUMO
runs are the shared 3-minute ones (tests/simulators/sumo/conftest.py) plus one overloaded
run with a short teleport time, which produces teleports and emergency braking."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pytest

from eventlog.schema import EVENT_KINDS, PLATOON_ROLES, VTYPES, SimulationResult
from simulators.macro import MacroConfig
from simulators.macro import simulate as macro_simulate
from simulators.micro import MicroConfig
from simulators.micro import simulate as micro_simulate

HAND_EVENT_KINDS = {
    "detector", "signal", "depart", "arrive", "teleport", "collision", "queue",
    "platoon_join", "platoon_leave", "platoon_split", "platoon_leader_change",
    "emergency_braking", "emergency_stop", "sumo_statistics",
    "detector_config", "detector_on", "detector_off", "phase_config", "phase", "phase_end",
    "edge_exit",
}  # fmt: skip
HAND_VTYPES = {"ordinary", "acc", "cacc"}
HAND_ROLES = {"standalone", "leader", "follower"}


def _values(table: pa.Table, column: str) -> set[str]:
    return {v for v in table.column(column).to_pylist() if v is not None}


def test_tuples_are_the_hand_lists() -> None:
    for got, want in ((EVENT_KINDS, HAND_EVENT_KINDS), (VTYPES, HAND_VTYPES)):
        assert len(got) == len(set(got)) and set(got) == want
    assert len(PLATOON_ROLES) == 3 and set(PLATOON_ROLES) == HAND_ROLES


def _check(result: SimulationResult) -> set[str]:
    """Assert the written values are in the tuples; return the event kinds written."""
    kinds = _values(result.events, "kind")
    assert kinds <= set(EVENT_KINDS), kinds - set(EVENT_KINDS)
    assert _values(result.events, "vtype") <= set(VTYPES)
    assert _values(result.steps, "vtype") <= set(VTYPES)
    roles = _values(result.steps, "platoon_role")
    assert roles <= set(PLATOON_ROLES), roles - set(PLATOON_ROLES)
    return kinds


def test_micro_and_macro_write_only_known_values() -> None:
    micro = micro_simulate(
        MicroConfig(replicates=2, share=0.5, kind="cacc", n_vehicles=10, duration_s=20)
    )
    assert _check(micro) == {"detector", "signal"}
    assert _values(micro.steps, "vtype") == HAND_VTYPES - {"acc"}  # a CACC batch
    macro = macro_simulate(MacroConfig())
    assert _check(macro) == {"detector", "signal"}


@pytest.mark.slow
def test_sumo_writes_only_known_values(
    cacc_run: SimulationResult, acc_run: SimulationResult, cache_dir: Path, short
) -> None:
    from simulators.sumo import simulate

    kinds = _check(cacc_run) | _check(acc_run)
    jam = simulate(
        short(
            cache_dir, share=0.5, kind="cacc", demand_scale=2.0, time_to_teleport_s=20.0,
            duration_s=180.0, max_time_s=300.0,
        )
    )  # fmt: skip
    kinds |= _check(jam)
    # what these runs are known to produce (collisions and emergency stops are rarer)
    assert {"teleport", "queue", "sumo_statistics", "platoon_join", "depart"} <= kinds
    controller = {"detector_config", "detector_on", "detector_off", "phase_config", "phase"}
    assert controller | {"edge_exit"} <= kinds  # phase_end: actuated programs only
    assert _values(cacc_run.steps, "platoon_role") == HAND_ROLES
    assert _values(cacc_run.steps, "vtype") == {"ordinary", "cacc"}
    assert _values(acc_run.steps, "vtype") == {"ordinary", "acc"}


@pytest.mark.parametrize("kind", ["emergency_braking", "emergency_stop"])
def test_emergency_kinds_are_the_log_entry_kinds(kind: str) -> None:
    """The emergency events take their kind from SUMO's log entries (run.py)."""
    from simulators.sumo.outputs import parse_message_log

    line = {
        "emergency_braking": "Warning: Vehicle 'a' performs emergency braking on lane 'm1_0' "
        "with decel=9.00, wished=4.50, severity=1.00, time=12.30.",
        "emergency_stop": "Warning: Vehicle 'a' performs emergency stop at the end of lane "
        "'m1_0' because of a red traffic light (decel=-14.36, offset=0.75), time=12.30.",
    }[kind]
    (entry,) = parse_message_log(line)
    assert entry.kind == kind and kind in EVENT_KINDS
