"""Import a signal controller's high-resolution event log (the Indiana enumeration).

``import_hires(data_dir, events, config)`` reads a log with the columns TimeStamp, DeviceId,
EventId, Parameter (Parquet or CSV, as the ``atspm`` package and UDOT's ATSPM read them) and
optionally its detector configuration (DeviceId, Phase, Parameter, Function, and the
optional DistanceFromStopBar in feet), checks both, and writes one verified batch per device
(simulator ``hires``) through the store's normal batch writing (``pipeline.store.store``:
atomic, manifest, verified reads). The events follow the event-log contract
(``eventlog.schema``) as docs/atspm.md describes:

- 1 / 8 / 10 / 11 (begin green, begin yellow clearance, begin red clearance, end red
  clearance) -> kind ``phase``, ``source`` = device, detail ``phase=<P>;state=<green|yellow|
  red_clearance|red>``;
- 4 / 5 / 6 (gap-out, max-out, force-off) -> kind ``phase_end``, detail
  ``phase=<P>;reason=<gap_out|max_out|force_off>``;
- 82 / 81 (detector on / off) -> kinds ``detector_on`` / ``detector_off``, ``source`` = the
  detector channel;
- every other known code -> kind ``controller``, ``source`` = device, detail
  ``event_id=<E>;parameter=<P>``;
- each configured detector -> one ``detector_config`` event at the device's first event,
  ``source`` = channel, detail ``device=..;channel=..;phase=..;function=..;lane=;
  distance_m=..;label=<the configuration's Function as written>``.

Time: ``t`` is seconds since midnight of the file's first timestamp (``origin`` in each
run's ``config_json``), the same origin for every device of the file, so that ``t`` is the
time of day on the first day. Timestamps are kept to the microsecond.

Identity: a batch id is ``hires-<digest>`` of the device, the origin, a SHA-256 of the
device's content (its events' times, ids and parameters in time order, and its configured
detectors) and the event-log contract's code (``eventlog.identity.code_digest('hires')``):
the same device's log imported twice, from any file name or format, is stored once; a
change of the contract makes the import stale (import it again). The SHA-256 of the files
themselves is recorded in each run's ``config_json``.

Refused, with one line and nothing written: a file that is neither ``.parquet`` nor ``.csv``
or cannot be read, a missing or unknown column, an empty log, a null value, a non-integer
EventId or Parameter, a timestamp earlier than the one before it of the same device (in the
file's row order), an event id outside the known codes (:data:`KNOWN_EVENT_RANGES`), a
configuration with an unknown Function, a row twice, or a detector the log never reports
(no event 81 or 82 of that device and channel).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from eventlog.identity import code_digest, run_id_for
from eventlog.schema import SIM_RUNS_SCHEMA, SimulationResult, events_schema, steps_schema
from pipeline.errors import AcclabError
from pipeline.store import store

SIMULATOR = "hires"
EVENTS_COLUMNS = ("TimeStamp", "DeviceId", "EventId", "Parameter")
CONFIG_COLUMNS = ("DeviceId", "Phase", "Parameter", "Function")
CONFIG_OPTIONAL = ("DistanceFromStopBar",)  # feet, as UDOT's ATSPM configures detectors
FEET_M = 0.3048

# Known event ids: the Indiana enumeration's range (0-255, its reserved codes included), the
# MAXTIME extensions the atspm package reads (300-320: split and coordination reports) and
# MaxView's communication status codes (400, 500-503). Anything else (negative ids, the
# synthetic 900s the atspm package keeps between its own runs) is refused.
KNOWN_EVENT_RANGES = ((0, 255), (300, 320), (400, 400), (500, 503))
PHASE_STATES = {1: "green", 8: "yellow", 10: "red_clearance", 11: "red"}
PHASE_ENDS = {4: "gap_out", 5: "max_out", 6: "force_off"}
DETECTOR_KINDS = {82: "detector_on", 81: "detector_off"}
# the event kind only an imported log writes (every Indiana code without an acclab kind);
# eventlog.schema.EVENT_KINDS holds what the simulators write
CONTROLLER_KIND = "controller"
IMPORTED_EVENT_KINDS = (CONTROLLER_KIND,)
# the configuration's Function (case, spaces and underscores ignored) -> acclab's function
FUNCTIONS = {
    "presence": "stop_bar_presence",
    "advance": "advance_count",
    "stopbarcount": "stop_bar_count",
    "yellowred": "stop_bar_count",
}
_MAX_CODE = 1024
IMPORT_THREADS = 2  # devices written at once (each holds its table in memory; 2 cores suffice)
_MAX_PAIRS = 1 << 22  # (event id, parameter) pairs: a table of 4 M booleans at most

Progress = Callable[[str, int, int], None]  # (what, done, total)


@dataclass(frozen=True)
class ImportedLog:
    """What one import wrote: a batch per device."""

    batches: tuple[store.BatchInfo, ...]
    devices: tuple[str, ...]
    n_events: int
    n_detectors: int


def known_event_id(event_id: np.ndarray) -> np.ndarray:
    """True where an event id is one of :data:`KNOWN_EVENT_RANGES`."""
    ok = np.zeros(event_id.shape, dtype=bool)
    for low, high in KNOWN_EVENT_RANGES:
        ok |= (event_id >= low) & (event_id <= high)
    return ok


def _encode(values: pa.Array) -> pa.Array:
    """Percent-encode ``%``, ``;`` and ``=`` in detail values (eventlog.schema)."""
    out = pc.replace_substring(values, "%", "%25")
    out = pc.replace_substring(out, ";", "%3B")
    return pc.replace_substring(out, "=", "%3D")


def _read(path: Path, what: str) -> pa.Table:
    if not path.is_file():
        raise AcclabError(f"{what} {path} does not exist")
    suffix = path.suffix.lower()
    try:
        if suffix == ".parquet":
            return pq.read_table(path)
        if suffix == ".csv":
            return pacsv.read_csv(path)
    except (pa.ArrowException, OSError) as exc:
        message = " ".join(str(exc).split())
        raise AcclabError(f"{what} {path.name} is not readable: {message}") from None
    raise AcclabError(f"{what} {path.name} must be a .parquet or .csv file")


def _columns(
    table: pa.Table, required: tuple[str, ...], optional: tuple[str, ...], what: str
) -> pa.Table:
    """The table with its columns renamed to the canonical spelling (names are matched
    without regard to case); a missing or unknown column is an error."""
    canonical = {c.lower(): c for c in (*required, *optional)}
    names = []
    for name in table.column_names:
        if name.lower() not in canonical:
            expected = ", ".join(required)
            raise AcclabError(f"{what}: unknown column {name!r} (expected {expected})")
        names.append(canonical[name.lower()])
    if len(set(names)) != len(names):
        raise AcclabError(f"{what}: a column appears twice")
    missing = [c for c in required if c not in names]
    if missing:
        raise AcclabError(f"{what}: missing column {missing[0]!r}")
    table = table.rename_columns(names)
    for name in table.column_names:
        if table.column(name).null_count:
            raise AcclabError(f"{what}: column {name} has empty values")
    return table


def _integers(table: pa.Table, name: str, what: str, dtype: type = np.int64) -> np.ndarray:
    """A column as integers (``dtype``: int64, or the int32 an event id fits), converted
    chunk by chunk into one array (a big log: no second copy of the whole column)."""
    try:
        column = table.column(name).cast(pa.int64())
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        raise AcclabError(f"{what}: column {name} must hold integers") from None
    return _concatenate([c.to_numpy().astype(dtype, copy=False) for c in column.chunks], dtype)


def _concatenate(parts: list[np.ndarray], dtype: type) -> np.ndarray:
    return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)


def _devices(table: pa.Table, what: str) -> pa.Array:
    column = table.column("DeviceId")
    if pa.types.is_floating(column.type):
        column = column.cast(pa.int64())  # 1136.0 -> 1136; 1136.5 is an error
    try:
        return pc.utf8_trim_whitespace(column.cast(pa.string())).combine_chunks()
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        raise AcclabError(f"{what}: column DeviceId must hold integers or text") from None


def _timestamps_us(table: pa.Table) -> np.ndarray:
    column = table.column("TimeStamp")
    try:
        if pa.types.is_timestamp(column.type):
            column = column.cast(pa.timestamp("us", tz=column.type.tz))
        else:
            column = column.cast(pa.string()).cast(pa.timestamp("us"))
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        raise AcclabError("EVENTS: column TimeStamp must hold timestamps") from None
    return column.cast(pa.int64()).to_numpy()


def _sha256(path: Path | None) -> str | None:
    if path is None:
        return None
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass(frozen=True)
class _Config:
    device: pa.Array
    phase: np.ndarray
    channel: np.ndarray
    function: pa.Array  # acclab's name
    label: pa.Array  # as written
    distance_m: pa.Array  # float, null when unknown


def read_config(path: Path) -> _Config:
    """The detector configuration, checked on its own (functions known, no row twice)."""
    what = "CONFIG"
    table = _columns(_read(path, what), CONFIG_COLUMNS, CONFIG_OPTIONAL, what)
    if table.num_rows == 0:
        raise AcclabError(f"{what} {path.name} names no detector")
    label = pc.utf8_trim_whitespace(table.column("Function").cast(pa.string())).combine_chunks()
    keys = pc.replace_substring_regex(pc.utf8_lower(label), "[ _]", "")
    functions = []
    for key, written in zip(keys.to_pylist(), label.to_pylist(), strict=True):
        if key not in FUNCTIONS:
            known = ", ".join(("Presence", "Advance", "Yellow_Red", "stop bar count"))
            raise AcclabError(f"{what}: unknown Function {written!r} (known: {known})")
        functions.append(FUNCTIONS[key])
    if "DistanceFromStopBar" in table.column_names:
        try:
            feet = table.column("DistanceFromStopBar").cast(pa.float64())
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
            raise AcclabError(f"{what}: column DistanceFromStopBar must hold numbers") from None
        distance = pc.multiply(feet, FEET_M).combine_chunks()
    else:
        distance = pa.nulls(table.num_rows, pa.float64())
    config = _Config(
        device=_devices(table, what),
        phase=_integers(table, "Phase", what),
        channel=_integers(table, "Parameter", what),
        function=pa.array(functions, pa.string()),
        label=label,
        distance_m=distance,
    )
    seen: set[tuple[str, int, int]] = set()
    for row in zip(config.device.to_pylist(), config.channel.tolist(), config.phase.tolist(),
                   strict=True):  # fmt: skip
        if row in seen:
            raise AcclabError(f"{what}: detector {row[1]} of device {row[0]} phase {row[2]} twice")
        seen.add(row)
    return config


@dataclass
class _Log:
    device_index: np.ndarray  # index into devices
    devices: list[str]
    order: np.ndarray  # the rows by device, in time order within each
    bounds: np.ndarray  # device d's rows are order[bounds[d] : bounds[d + 1]]
    detectors: list[set[int]]  # each device's channels with an 81 or 82
    ts_us: np.ndarray
    event_id: np.ndarray
    parameter: np.ndarray


def read_log(path: Path) -> _Log:
    """The event log, checked: columns, values, known ids, time order within a device."""
    what = "EVENTS"
    table = _columns(_read(path, what), EVENTS_COLUMNS, (), what)
    if table.num_rows == 0:
        raise AcclabError(f"{what} {path.name} has no events")
    event_id = _integers(table, "EventId", what, np.int32)
    parameter = _integers(table, "Parameter", what)
    unknown = ~known_event_id(event_id)
    if unknown.any():
        bad = np.unique(event_id[unknown])
        raise AcclabError(
            f"{what}: unknown event id {bad[0]} ({int(unknown.sum())} events; known: "
            + ", ".join(f"{a}-{b}" if a != b else f"{a}" for a, b in KNOWN_EVENT_RANGES)
            + ")"
        )
    ts_us = _timestamps_us(table)
    index, devices = _device_index(table, what)
    del table
    # by device, file order within (stable); the file order must be time order
    order = np.argsort(index, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(np.bincount(index, minlength=len(devices)))])

    def device_pass(d: int) -> tuple[int | None, set[int]]:
        """(the first row that goes back in time, if any; the channels with an 81 or 82)"""
        rows = order[bounds[d] : bounds[d + 1]]
        found = np.flatnonzero(np.diff(ts_us[rows]) < 0)
        codes = event_id[rows]
        channels = parameter[rows][(codes == 81) | (codes == 82)]
        return (int(rows[found[0] + 1]) if found.size else None), set(_distinct(channels))

    with ThreadPoolExecutor(max_workers=IMPORT_THREADS) as pool:  # numpy releases the GIL
        passes = list(pool.map(device_pass, range(len(devices))))
    rows = [r for r, _ in passes if r is not None]
    if rows:
        raise AcclabError(
            f"{what}: timestamps go backwards for device {devices[index[rows[0]]]} at row "
            f"{rows[0] + 1} (each device's events must be in time order)"
        )
    detectors = [channels for _, channels in passes]
    return _Log(index, devices, order, bounds, detectors, ts_us, event_id, parameter)


def _distinct(values: np.ndarray) -> list[int]:
    """The distinct integers of ``values`` (a table of their range where it is small)."""
    if values.size == 0:
        return []
    low, high = int(values.min()), int(values.max())
    if high - low >= _MAX_PAIRS:
        return np.unique(values).tolist()
    present = np.zeros(high - low + 1, dtype=bool)
    present[values - low] = True
    return (np.flatnonzero(present) + low).tolist()


def _device_index(table: pa.Table, what: str) -> tuple[np.ndarray, list[str]]:
    """(index of each row's device in the list, the devices as text): the few distinct
    values are converted, never the column."""
    column = table.column("DeviceId")
    if pa.types.is_floating(column.type):
        try:
            column = column.cast(pa.int64())  # 1136.0 -> 1136; 1136.5 is an error
        except pa.ArrowInvalid:
            raise AcclabError(f"{what}: column DeviceId must hold integers or text") from None
    uniques = pc.unique(column)
    names = [str(v).strip() for v in uniques.to_pylist()]
    devices = sorted(set(names), key=names.index)
    remap = np.array([devices.index(n) for n in names], dtype=np.int32)
    if pa.types.is_integer(column.type):  # a table of every id in their range: no hashing
        low, high = int(pc.min(uniques).as_py()), int(pc.max(uniques).as_py())
        if high - low < _MAX_PAIRS:
            lookup = np.zeros(high - low + 1, dtype=np.int32)
            lookup[uniques.to_numpy().astype(np.int64) - low] = remap
            parts = [lookup[c.to_numpy().astype(np.int64) - low] for c in column.chunks]
            return _concatenate(parts, np.int32), devices
    position = pc.index_in(column, value_set=uniques).to_numpy().astype(np.int32)
    return remap[position], devices


def _check_detectors(log: _Log, config: _Config) -> None:
    """Every configured detector appears in the log (an 81 or 82 of its device and channel)."""
    position = {d: i for i, d in enumerate(log.devices)}
    for device, channel in zip(config.device.to_pylist(), config.channel.tolist(), strict=True):
        d = position.get(device)
        if d is None or channel not in log.detectors[d]:
            raise AcclabError(
                f"CONFIG: detector {channel} of device {device} never reports in the log "
                "(no event 81 or 82)"
            )


def _lookup(mapping: dict[int, str], default: str | None) -> pa.Array:
    values = [mapping.get(code, default) for code in range(_MAX_CODE)]
    return pa.array(values, pa.string())


_KIND = _lookup(
    {**dict.fromkeys(PHASE_STATES, "phase"), **dict.fromkeys(PHASE_ENDS, "phase_end"),
     **DETECTOR_KINDS}, CONTROLLER_KIND,
)  # fmt: skip
_KEY1 = _lookup({**dict.fromkeys(PHASE_STATES, "phase="), **dict.fromkeys(PHASE_ENDS, "phase=")},
                "event_id=")  # fmt: skip
_KEY2 = _lookup({**dict.fromkeys(PHASE_STATES, ";state="),
                 **dict.fromkeys(PHASE_ENDS, ";reason=")}, ";parameter=")  # fmt: skip
_VALUE2 = _lookup({**PHASE_STATES, **PHASE_ENDS}, None)


# the text columns of an imported log's events are dictionaries (few values each: a run id,
# the kinds, the device and detector channels, one detail per event id and parameter);
# pipeline.store writes them as they are, and readers see events_schema's strings
_TEXT_COLUMNS = ("run_id", "kind", "source", "detail")
_EVENTS_DICTIONARY_SCHEMA = pa.schema(
    [f.with_type(pa.dictionary(pa.int32(), f.type)) if f.name in _TEXT_COLUMNS else f
     for f in events_schema()]
)  # fmt: skip


def _events_table(
    run_id: str, device: str, t_s: np.ndarray, event_id: np.ndarray, parameter: np.ndarray
) -> pa.Table:
    """One device's events in the event-log schema (its text columns as dictionaries): the
    texts of each distinct (event id, parameter), then each row's index among them."""
    combos = _combinations(event_id, parameter)
    if combos is None:  # a parameter range too wide for a table of pairs: the rows' own
        inverse, unique_event_id, unique_parameter = None, event_id, parameter
    else:
        inverse, unique_event_id, unique_parameter = combos
    codes = pa.array(unique_event_id.astype(np.int32))
    is_det = pa.array((unique_event_id == 81) | (unique_event_id == 82))
    param_text, detail = _texts(unique_event_id, unique_parameter)
    source = pc.if_else(is_det, param_text, pa.scalar(device, pa.string()))
    n = len(t_s)
    columns = {
        "run_id": pa.DictionaryArray.from_arrays(
            pa.array(np.zeros(n, dtype=np.int32)), pa.array([run_id], pa.string())
        ),
        "t": pa.array(t_s, pa.float64()),
        "kind": _dictionary(_KIND.take(codes), inverse),
        "source": _dictionary(source, inverse),
        "veh_id": pa.nulls(n, pa.int32()), "vtype": pa.nulls(n, pa.string()),
        "v": pa.nulls(n, pa.float64()), "gap": pa.nulls(n, pa.float64()),
        "detail": _dictionary(detail, inverse),
    }  # fmt: skip
    return pa.table(columns, schema=_EVENTS_DICTIONARY_SCHEMA)


def _dictionary(values: pa.Array, inverse: pa.Array | None) -> pa.DictionaryArray:
    """``values`` (one per distinct pair) of every row, as a dictionary of their distinct
    texts (in the order they first appear: the same log gives the same dictionary)."""
    encoded = pc.dictionary_encode(values)
    indices = encoded.indices if inverse is None else encoded.indices.take(inverse)
    return pa.DictionaryArray.from_arrays(indices, encoded.dictionary)


def _texts(event_id: np.ndarray, parameter: np.ndarray) -> tuple[pa.Array, pa.Array]:
    """(the parameter as text, the detail) of events: 'phase=..;state=..' for phase states,
    'phase=..;reason=..' for phase ends, 'event_id=..;parameter=..' for the rest, null for
    detector on/off (eventlog.schema)."""
    codes = pa.array(event_id.astype(np.int32))
    param_text = pa.array(parameter).cast(pa.string())
    is_det = pa.array((event_id == 81) | (event_id == 82))
    named = pa.array(np.isin(event_id, [*PHASE_STATES, *PHASE_ENDS]))
    value1 = pc.if_else(named, param_text, pa.array(event_id).cast(pa.string()))
    value2 = pc.if_else(named, _VALUE2.take(codes), param_text)
    detail = pc.binary_join_element_wise(_KEY1.take(codes), value1, _KEY2.take(codes), value2, "")
    detail = pc.if_else(is_det, pa.nulls(len(codes), pa.string()), detail)
    return param_text, detail


def _combinations(
    event_id: np.ndarray, parameter: np.ndarray
) -> tuple[pa.Array, np.ndarray, np.ndarray] | None:
    """(each row's index among the distinct (event id, parameter) pairs, their event ids,
    their parameters), from a table of every pair the chunk's parameter range allows; None
    where that range is too wide for one."""
    low, high = int(parameter.min()), int(parameter.max())
    width = high - low + 1
    if width * _MAX_CODE > _MAX_PAIRS:
        return None
    key = event_id.astype(np.int64) * width + (parameter - low)
    present = np.zeros(_MAX_CODE * width, dtype=bool)
    present[key] = True
    pairs = np.flatnonzero(present)
    inverse = pa.array((np.cumsum(present) - 1)[key].astype(np.int32))
    return inverse, (pairs // width).astype(event_id.dtype), pairs % width + low


def _config_events(run_id: str, device: str, t0_s: float, config: _Config) -> pa.Table:
    mask = pc.equal(config.device, device)
    idx = np.flatnonzero(mask.to_numpy(zero_copy_only=False))
    rows = []
    for i in idx:
        distance = config.distance_m[int(i)].as_py()
        label = _encode(pa.array([config.label[int(i)].as_py()])).to_pylist()[0]
        dev = _encode(pa.array([device])).to_pylist()[0]
        rows.append(
            {
                "run_id": run_id, "t": t0_s, "kind": "detector_config",
                "source": str(int(config.channel[i])),
                "detail": f"device={dev};channel={int(config.channel[i])};"
                f"phase={int(config.phase[i])};function={config.function[int(i)].as_py()};"
                f"lane=;distance_m={'' if distance is None else repr(round(distance, 6))};"
                f"label={label}",
            }
        )  # fmt: skip
    table = pa.Table.from_pylist(rows, schema=events_schema())
    return pa.table(
        [pc.dictionary_encode(table[f.name]).cast(f.type) if f.name in _TEXT_COLUMNS
         else table[f.name] for f in _EVENTS_DICTIONARY_SCHEMA],
        schema=_EVENTS_DICTIONARY_SCHEMA,
    )  # fmt: skip


def _content_digest(
    ts_us: np.ndarray, event_id: np.ndarray, parameter: np.ndarray, config: _Config | None,
    device: str,
) -> str:  # fmt: skip
    """SHA-256 of one device's events (time, id, parameter, in time order) and its
    configured detectors: the same device's log from any file names the same batch."""
    h = hashlib.sha256()
    for values in (ts_us, event_id, parameter):
        h.update(np.ascontiguousarray(values, dtype=np.int64).tobytes())
    if config is not None:
        mask = np.asarray(pc.equal(config.device, device).to_numpy(zero_copy_only=False))
        for i in np.flatnonzero(mask):
            h.update(
                f"|{config.channel[i]},{config.phase[i]},{config.label[int(i)].as_py()},"
                f"{config.distance_m[int(i)].as_py()}".encode()
            )
    return h.hexdigest()


def _write_device(
    data_dir: Path, log: _Log, rows: np.ndarray, device: str, cfg: _Config | None,
    origin: str, origin_us: int, *, code: str, run_config_files: dict, started: float,
) -> store.BatchInfo:  # fmt: skip
    """One device's batch: its events in the event-log schema, its runs row, written."""
    ts_us, event_id, parameter = log.ts_us[rows], log.event_id[rows], log.parameter[rows]
    identity = {
        "config": {"device": device, "origin": origin,
                   "content_sha256": _content_digest(ts_us, event_id, parameter, cfg, device)},
        "code": code, "engine": "", "inputs": "",
    }  # fmt: skip
    digest = hashlib.sha256(
        json.dumps(identity, sort_keys=True, separators=(",", ":")).encode()
    ).hexdigest()[:12]
    batch_id = f"{SIMULATOR}-{digest}"
    run_id = run_id_for(SIMULATOR, digest, 0)
    t_s = (ts_us - origin_us) / 1e6
    events = _events_table(run_id, device, t_s, event_id, parameter)
    if cfg is not None:  # one dictionary per column for both parts, written as it is
        events = pa.concat_tables(
            [_config_events(run_id, device, float(t_s[0]), cfg), events]
        ).unify_dictionaries()
    run_config = {"device": device, "origin": origin, **run_config_files}
    config_json = json.dumps(run_config, sort_keys=True, separators=(",", ":"))
    runs = pa.table(
        {
            "run_id": [run_id], "simulator": [SIMULATOR], "scenario": [device],
            "experiment": ["field log"], "model": [None], "a_max": [None],
            "kind": [None], "share": [None], "placement": [None], "pattern": [None],
            "seed": [None], "replicate": [0], "dt_s": [None],
            "duration_s": [float(t_s[-1] - t_s[0])],
            "count_window_start_s": [float(t_s[0])], "count_window_s": [None],
            "config_json": [config_json],
        },
        schema=SIM_RUNS_SCHEMA,
    )  # fmt: skip
    result = SimulationResult(runs=runs, steps=steps_schema().empty_table(), events=events)
    return store.write_batch(
        data_dir, batch_id, result, simulator=SIMULATOR, config=run_config,
        identity=identity, case_id=batch_id, seed=0, sweep_id=None,
        simulate_s=time.perf_counter() - started,
    )  # fmt: skip


def import_hires(
    data_dir: Path,
    events: Path,
    config: Path | None = None,
    *,
    progress: Progress | None = None,
) -> ImportedLog:
    """Check the log (and its configuration) whole, then write one batch per device."""
    events, config = Path(events), (Path(config) if config is not None else None)
    started = time.perf_counter()
    say = progress or (lambda _what, _done, _total: None)
    say("reading", 0, 1)
    # the files' SHA-256 meanwhile (hashlib releases the GIL)
    with ThreadPoolExecutor(max_workers=1) as hasher:
        digests = hasher.submit(lambda: (_sha256(events), _sha256(config)))
        log = read_log(events)
        cfg = read_config(config) if config is not None else None
        if cfg is not None:
            _check_detectors(log, cfg)
        sha_events, sha_config = digests.result()
    say("reading", 1, 1)
    origin_us = int(np.min(log.ts_us)) // 86_400_000_000 * 86_400_000_000
    origin = np.datetime64(origin_us, "us").astype("datetime64[s]").item().isoformat()
    order = log.order
    n = len(order)
    bounds = log.bounds

    files = {"events_file": events.name, "events_sha256": sha_events,
             "config_file": config.name if config is not None else None,
             "config_sha256": sha_config}  # fmt: skip
    # devices are written side by side: Parquet encoding, hashing and fsync release the GIL
    # (each batch is atomic on its own, so an interrupted import keeps whole devices only)
    # the contract's code digest once, here: it parses source files, and CPython 3.11's
    # ast.parse fails at random when two threads run it at once
    code = code_digest(SIMULATOR)
    written: list[store.BatchInfo | None] = [None] * len(log.devices)
    done = 0
    say("importing", 0, n)
    pool = ThreadPoolExecutor(max_workers=min(IMPORT_THREADS, len(log.devices)))
    try:
        futures = {
            pool.submit(
                _write_device, data_dir, log, order[bounds[d] : bounds[d + 1]], device, cfg,
                origin, origin_us, code=code, run_config_files=files, started=started,
            ): d
            for d, device in enumerate(log.devices)
        }  # fmt: skip
        for future in as_completed(futures):
            d = futures[future]
            written[d] = future.result()
            done += int(bounds[d + 1] - bounds[d])
            say("importing", done, n)
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    devices = tuple(log.devices)
    del log, futures
    pa.default_memory_pool().release_unused()  # the log's buffers back to the system
    return ImportedLog(
        batches=tuple(b for b in written if b is not None),
        devices=devices,
        n_events=n,
        n_detectors=0 if cfg is None else len(cfg.channel),
    )
