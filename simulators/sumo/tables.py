"""The tables of a SUMO run: vehicle numbering, the events buffer, Arrow tables."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import pyarrow as pa

from simulators.sumo.manager import PlatoonManager
from simulators.sumo.scenario import Trip

# steps.cf_mode: acclab's vType ids (a scenario's own vTypes are recorded as "ordinary").
CF_MODES = frozenset({"ordinary", "acc", "cacc", "cacc_follower"})


def detail_value(text: str) -> str:
    """A value for an event ``detail`` (``key=value;key=value``): ``%``, ``;`` and ``=``
    percent-encoded (``%25``, ``%3B``, ``%3D``); any other text as it is."""
    return text.replace("%", "%25").replace(";", "%3B").replace("=", "%3D")


def depart_extra(
    vtype_id: str, vclass: str, route_id: str, first: str, last: str, length_m: float
) -> str:
    """The vehicle fields of a ``depart`` detail after ``sumo_id``: ``;vtype_id=..;vclass=..;
    route_id=..;from=..;to=..;length_m=..`` (``route_id`` empty for trips and inline
    routes; ``from``/``to`` the first and last edge of its route)."""
    return (
        f";vtype_id={detail_value(vtype_id)};vclass={detail_value(vclass)}"
        f";route_id={detail_value(route_id)};from={detail_value(first)}"
        f";to={detail_value(last)};length_m={length_m:g}"
    )


class VehIds:
    """SUMO vehicle id -> the int32 ``veh_id`` of the tables.

    A vehicle of the scenario's trip list gets its index in that list (deterministic: the
    list is a function of the config and seed); a vehicle SUMO knows but the list does not
    (one SUMO creates itself) gets the next number in first-seen order. SUMO's own id is
    kept in the vehicle's ``depart`` event (``sumo_id=...``)."""

    def __init__(self, trips: Iterable[Trip]) -> None:
        self.index: dict[str, int] = {}
        for tr in trips:
            self.index.setdefault(tr.veh_id, len(self.index))

    def __call__(self, veh: str | None) -> int | None:
        if not veh:
            return None
        i = self.index.get(veh)
        if i is None:
            i = self.index[veh] = len(self.index)
        return i

    def label(self, veh: str) -> str:
        """The number as text, for vehicle ids inside ``detail`` strings."""
        return str(self(veh))


class EventLog:
    """Column buffers for the events table (vehicle ids stored as their numbers)."""

    def __init__(self, ids: VehIds) -> None:
        self.ids = ids
        self.cols: dict[str, list[Any]] = {
            k: [] for k in ("t", "kind", "source", "veh_id", "vtype", "v", "gap", "detail")
        }

    def add(
        self,
        t: float,
        kind: str,
        source: str | None,
        veh: str | None,
        vtype: str | None,
        v: float | None,
        gap: float | None,
        detail: str | None,
    ) -> int:
        """Append one event; returns its row index (for details filled in after the run)."""
        c = self.cols
        c["t"].append(t)
        c["kind"].append(kind)
        c["source"].append(source)
        c["veh_id"].append(self.ids(veh))
        c["vtype"].append(vtype)
        c["v"].append(v)
        c["gap"].append(gap)
        c["detail"].append(detail)
        return len(c["t"]) - 1


def dict_array(values: list[Any], typ: pa.DataType) -> pa.Array:
    """Dictionary-encode ``values`` with the schema's index type. No fallback: the int8
    columns hold a handful of values (vtype: 3 classes, platoon_role: 3 roles, cf_mode:
    :data:`CF_MODES`), edges and lanes have int32 indices; a failing cast is a bug to see,
    not a schema to change silently."""
    return pa.array(values, pa.string()).dictionary_encode().cast(typ)


def build_table(cols: dict[str, list[Any]], schema: pa.Schema, run_id: str) -> pa.Table:
    n = len(next(iter(cols.values())))
    arrays = []
    fields = []
    for f in schema:
        if f.name == "run_id":
            a = pa.array([run_id] * n, pa.string())
        elif pa.types.is_dictionary(f.type):
            a = dict_array(cols[f.name], f.type)
        else:
            a = pa.array(cols[f.name], f.type)
        arrays.append(a)
        fields.append(pa.field(f.name, a.type, nullable=f.nullable))
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


STEP_COLUMNS = (
    "t",
    "veh_id",
    "vtype",
    "edge",
    "lane",
    "x",
    "odometer_m",
    "v",
    "a",
    "gap",
    "leader_id",
    "cf_mode",
    "platoon_id",
    "platoon_role",
)


def record_steps(
    steps: dict[str, list[Any]],
    t: float,
    res: dict[str, dict[int, Any]],
    classes: dict[str, str],
    manager: PlatoonManager | None,
    tc: Any,
    num: VehIds,
) -> None:
    ids = sorted(res, key=num)
    rows = [res[v] for v in ids]
    leaders = [r[tc.VAR_LEADER] for r in rows]
    steps["t"].extend([t] * len(ids))
    steps["veh_id"].extend([num(v) for v in ids])
    steps["vtype"].extend([classes[v] for v in ids])
    for col, key in (
        ("edge", tc.VAR_ROAD_ID),
        ("lane", tc.VAR_LANE_ID),
        ("odometer_m", tc.VAR_DISTANCE),
        ("v", tc.VAR_SPEED),
        ("a", tc.VAR_ACCELERATION),
    ):
        steps[col].extend([r[key] for r in rows])
    # acclab's vType in effect; a scenario's own vType (a .sumocfg run) is "ordinary"
    steps["cf_mode"].extend(
        [r[tc.VAR_TYPE] if r[tc.VAR_TYPE] in CF_MODES else "ordinary" for r in rows]
    )
    steps["x"].extend([None] * len(ids))  # no corridor coordinate in SUMO (schema.py)
    steps["gap"].extend([g if lead else None for lead, g in leaders])
    steps["leader_id"].extend([num(lead) for lead, _ in leaders])
    if manager is None:
        steps["platoon_id"].extend([None] * len(ids))
        steps["platoon_role"].extend([None] * len(ids))
    else:
        pr = [manager.platoon_of(v) for v in ids]
        steps["platoon_id"].extend([p for p, _ in pr])
        steps["platoon_role"].extend([r for _, r in pr])
