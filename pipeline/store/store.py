"""The run store: one directory per batch, written whole or not at all, read only verified.

Layout: ``<data-dir>/store/<batch_id>/{runs,steps,events[,links]}.parquet`` plus
``manifest.json`` (identity, full config, seed, code version, versions of the libraries,
timings, row counts, sizes and SHA-256 of every file). Beside the batches:
``sweeps/`` (what every sweep asked for), ``studies/`` (pipeline.store.studies), ``.index/`` (the
catalog's cache, pipeline.store.index) and ``.quarantine/`` (batches that failed verification).

Identity. A batch id is ``<simulator>-<identity digest>``: the digest covers the full config,
the code of the simulator and the engine version (``eventlog.identity``), so the same
experiment at the same code is stored once and a second request for it is answered from
the store. A batch whose manifest records other code or another engine is *stale*: it stays
in the store, listed by ``acclab runs --stale``, removed by ``acclab prune --stale``, and
never read by default.

Writes. A batch is written into ``store/.tmp-<batch_id>-<host>-<pid>-<n>/``; every file and
the directory are fsynced, the directory is renamed into place, and the store directory is
fsynced, so a batch either appears complete or not at all, also after a power loss
(``ACCLAB_FSYNC=0`` skips the syncs, :func:`fsync_enabled`: then only a killed process). A
temporary directory is removed by a later write only when it belongs to this host and its
process is gone, or when it is older than ``STALE_TMP_AGE_S`` (another host's, on a shared
file system, is never removed while it may still be written).

Reads. :func:`read_manifest` validates a manifest against :class:`Manifest` (pydantic) before
anything uses it: valid JSON of the wrong shape (``[]``, ``{}``, a missing key) is damage,
like a file that does not parse. :func:`verify_batch` checks a batch cheaply (files present,
sizes, Parquet footer row counts) or deeply (SHA-256). A batch that fails is moved to
``.quarantine/`` with a ``reason.txt`` by :func:`set_aside`, wherever that happens (``verify``,
the catalog, a re-run), and :func:`set_aside` says so in one line on stderr naming the batch,
what was wrong and what happens next (computed again, or left for its study to recompute);
a directory without a manifest (an interrupted foreign copy, a hand edit) is set aside when
its batch is asked for again, so it never blocks a re-run.
"""

from __future__ import annotations

import datetime as dt
import itertools
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from eventlog.identity import sha256_file as _sha256
from eventlog.schema import RUNS_SCHEMA, SimulationResult, events_schema
from pipeline.errors import AcclabError, one_line

MANIFEST = "manifest.json"
SWEEPS_DIR = "sweeps"
STUDIES_DIR = "studies"
QUARANTINE_DIR = ".quarantine"
RESERVED = frozenset({SWEEPS_DIR, STUDIES_DIR})
STALE_TMP_AGE_S = 24 * 3600.0
_FLOAT_TYPES = (pa.float64(), pa.float32())
_tmp_counter = itertools.count()


@dataclass(frozen=True)
class BatchInfo:
    batch_id: str
    path: Path
    run_ids: tuple[str, ...]
    rows: dict[str, int]
    wall_s: float
    cached: bool
    warnings: tuple[str, ...] = ()


def store_root(data_dir: Path) -> Path:
    return Path(data_dir) / "store"


def host_name() -> str:
    """This host's name as it goes into temporary names (no dashes: they separate fields)."""
    return socket.gethostname().replace("-", "_") or "host"


@cache
def code_version() -> str:
    """Package version plus the git commit of the source tree (``-dirty`` if modified).

    Recorded for people; what decides whether a batch is current is its identity."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        base = version("acclab")
    except PackageNotFoundError:
        base = "0+unknown"
    here = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short=12", "HEAD"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return base
    return f"{base}+g{commit}{'-dirty' if dirty else ''}"


@cache
def library_versions() -> dict[str, str]:
    """Versions of the libraries a simulation's numbers may depend on (recorded, not keyed)."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for dist in ("numpy", "numba", "pyarrow", "duckdb", "eclipse-sumo", "libsumo"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            continue
    return out


# ---------------------------------------------------------------- listing and reading


def batch_dirs(data_dir: Path) -> list[Path]:
    """Every batch directory (complete or not), sorted by name."""
    root = store_root(data_dir)
    if not root.is_dir():
        return []
    return sorted(
        Path(e.path)
        for e in os.scandir(root)
        if e.is_dir(follow_symlinks=False) and not e.name.startswith(".")
        and e.name not in RESERVED
    )  # fmt: skip


def complete_batches(data_dir: Path) -> list[Path]:
    """Every batch directory with a manifest, sorted by name (not yet verified)."""
    return [p for p in batch_dirs(data_dir) if (p / MANIFEST).is_file()]


def batch_path(data_dir: Path, batch_id: str) -> Path:
    return store_root(data_dir) / batch_id


_TABLES = ("runs", "steps", "events", "links")


class Manifest(BaseModel):
    """What ``manifest.json`` must hold before any of it is used (unknown keys are kept:
    a newer writer may add some). Fields older stores lack are optional."""

    model_config = ConfigDict(extra="allow", strict=True)

    batch_id: str
    simulator: str
    run_ids: list[str]
    rows: dict[str, int]
    sha256: dict[str, str]
    timings_s: dict[str, float]
    config: dict[str, Any]
    seed: int = 0
    sweep_id: str | None = None
    identity: dict[str, Any] = Field(default_factory=dict)
    case_id: str | None = None
    code_version: str | None = None
    created_at: str | None = None
    sizes: dict[str, int] = Field(default_factory=dict)
    warnings: list[str] = Field(default_factory=list)

    @model_validator(mode="after")
    def _consistent(self) -> Manifest:
        unknown = sorted(set(self.rows) - set(_TABLES))
        if unknown:
            raise ValueError(f"rows names unknown tables {unknown}")
        if "runs" not in self.rows:
            raise ValueError("rows has no runs table")
        if any(n < 0 for n in self.rows.values()):
            raise ValueError("rows holds a negative count")
        if len(self.run_ids) != self.rows["runs"]:
            raise ValueError(f"{len(self.run_ids)} run ids for {self.rows['runs']} runs rows")
        if "simulate" not in self.timings_s:
            raise ValueError("timings_s has no simulate time")
        missing = [f"{t}.parquet" for t in self.rows if f"{t}.parquet" not in self.sha256]
        if missing:
            raise ValueError(f"no SHA-256 for {missing[0]}")
        return self


class ManifestError(ValueError):
    """A manifest that is missing, unreadable or not of the manifest's shape (one line)."""


def read_manifest(path: Path) -> dict:
    """The batch's manifest, validated (:class:`Manifest`); ManifestError says what is wrong."""
    file = path / MANIFEST
    try:
        text = file.read_text()
    except FileNotFoundError:
        raise ManifestError("manifest.json is missing") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ManifestError(f"manifest.json is unreadable ({type(exc).__name__})") from None
    try:
        body = json.loads(text)
    except ValueError:
        raise ManifestError("manifest.json is not valid JSON") from None
    if not isinstance(body, dict):
        raise ManifestError(f"manifest.json holds a JSON {type(body).__name__}, not an object")
    try:
        Manifest.model_validate(body)
    except ValidationError as exc:
        raise ManifestError(f"manifest.json is not a batch manifest: {one_line(exc)}") from None
    return body


def verify_batch(path: Path, manifest: dict | None = None, *, deep: bool = False) -> str | None:
    """None if the batch matches its manifest, else what is wrong (one line).

    Cheap: every file the manifest lists is present with its size and its Parquet footer's
    row count. Deep: also the SHA-256 of every file."""
    try:
        manifest = manifest if manifest is not None else read_manifest(path)
    except ManifestError as exc:
        return str(exc)
    sizes = manifest.get("sizes", {})
    for name, rows in manifest.get("rows", {}).items():
        file = path / f"{name}.parquet"
        try:
            size = file.stat().st_size
        except OSError:
            return f"{file.name} is missing"
        if file.name in sizes and size != sizes[file.name]:
            return f"{file.name} has {size} bytes, the manifest says {sizes[file.name]}"
        try:
            found = pq.ParquetFile(file).metadata.num_rows
        except Exception as exc:  # any unreadable footer
            return f"{file.name} is not readable Parquet ({' '.join(str(exc).split())[:80]})"
        if found != rows:
            return f"{file.name} has {found} rows, the manifest says {rows}"
        if deep and _sha256(file) != manifest.get("sha256", {}).get(file.name):
            return f"{file.name} does not match its SHA-256"
    return None


def quarantine(data_dir: Path, path: Path, reason: str) -> Path:
    """Move a batch directory aside into ``.quarantine/`` (never deleted) with its reason.
    Callers use :func:`set_aside`, which also says so."""
    folder = store_root(data_dir) / QUARANTINE_DIR
    folder.mkdir(parents=True, exist_ok=True)
    stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%S")
    target = folder / f"{path.name}-{stamp}-{os.getpid()}"
    os.rename(path, target)
    (target / "reason.txt").write_text(reason + "\n")
    _fsync_dir(folder)
    _fsync_dir(path.parent)
    return target


_said: set[str] = set()


def say(message: str, *, once: bool = False) -> None:
    """One line on stderr (``once``: once per process for the same message): the store's
    only voice."""
    if once and message in _said:
        return
    _said.add(message)
    print(f"acclab: {message}", file=sys.stderr, flush=True)


RECOMPUTE_LATER = "re-running the study that made it computes it again"
RECOMPUTE_NOW = "computing it again"


def set_aside(data_dir: Path, path: Path, problem: str, then: str = RECOMPUTE_LATER) -> bool:
    """Quarantine a damaged batch and say so in one line: the batch, what is wrong, where it
    went, ``then`` (what happens next). In a store that cannot be written the batch stays
    where it is and is not read. Every quarantine goes through here. True if it moved."""
    try:
        quarantine(data_dir, path, problem)
    except OSError as exc:
        say(
            f"batch {path.name} is damaged ({problem}); not read, and not quarantined "
            f"(cannot write the store: {exc.strerror or type(exc).__name__})",
            once=True,
        )
        return False
    say(f"batch {path.name} is damaged ({problem}); quarantined in store/{QUARANTINE_DIR}; {then}")
    return True


def existing_batch(data_dir: Path, batch_id: str) -> BatchInfo | None:
    """The stored batch ``batch_id`` if it is complete and verifies; a batch directory that
    does not verify (or has no manifest) is set aside, and None returned, so that the caller
    computes it again (the line says so)."""
    path = batch_path(data_dir, batch_id)
    if not path.is_dir():
        return None
    try:
        manifest = read_manifest(path)
    except ManifestError as exc:
        set_aside(data_dir, path, str(exc), RECOMPUTE_NOW)
        return None
    problem = verify_batch(path, manifest)
    if problem is None and manifest["batch_id"] != batch_id:
        problem = f"the manifest names batch {manifest['batch_id']!r}"
    if problem:
        set_aside(data_dir, path, problem, RECOMPUTE_NOW)
        return None
    return _info(path, manifest, cached=True)


def _info(path: Path, manifest: dict, *, cached: bool) -> BatchInfo:
    return BatchInfo(
        batch_id=manifest["batch_id"],
        path=path,
        run_ids=tuple(manifest["run_ids"]),
        rows=manifest["rows"],
        wall_s=manifest["timings_s"]["simulate"],
        cached=cached,
        warnings=tuple(manifest.get("warnings", ())),
    )


# ---------------------------------------------------------------- writing


def write_batch(
    data_dir: Path,
    batch_id: str,
    result: SimulationResult,
    *,
    simulator: str,
    config: dict,
    identity: dict,
    case_id: str,
    seed: int,
    sweep_id: str | None,
    simulate_s: float,
    warnings: list[str] | None = None,
) -> BatchInfo:
    """Write ``result`` as batch ``batch_id``; a no-op if that batch is already complete.

    ``identity`` is what the batch id digests (config, code, engine, inputs); ``case_id``
    the same without the seed. ``warnings`` (e.g. a step too coarse for the models) go into
    the manifest and the runs table's ``warnings`` column; ``config_json`` stays the
    canonical config."""
    found = existing_batch(data_dir, batch_id)
    if found is not None:
        return found
    root = store_root(data_dir)
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AcclabError(f"cannot create the store in {root}: {exc.strerror}") from None
    remove_stale_tmp(root)
    final = root / batch_id
    if final.exists() and not (final / MANIFEST).is_file():
        set_aside(data_dir, final, "manifest.json is missing", RECOMPUTE_NOW)
    tmp = root / f".tmp-{batch_id}-{host_name()}-{os.getpid()}-{next(_tmp_counter)}"
    try:
        tmp.mkdir()
    except OSError as exc:
        raise AcclabError(f"cannot write to the store {root}: {exc.strerror}") from None
    started = dt.datetime.now(dt.UTC)
    try:
        created_at = started.isoformat(timespec="seconds")
        tables = dict(result.tables())
        runs = _stored_runs(tables["runs"], batch_id, case_id, sweep_id, created_at, warnings or [])
        tables["runs"] = runs.select(STORED_RUNS_SCHEMA.names)
        checksums, rows, sizes = {}, {}, {}
        for name, table in tables.items():
            file = tmp / f"{name}.parquet"
            write_parquet(table, file, schema=events_schema() if name == "events" else None)
            _fsync_file(file)
            checksums[file.name] = _sha256(file)
            sizes[file.name] = file.stat().st_size
            rows[name] = table.num_rows
        write_s = (dt.datetime.now(dt.UTC) - started).total_seconds()
        run_ids = tables["runs"].column("run_id").to_pylist()
        manifest = {
            "batch_id": batch_id,
            "simulator": simulator,
            "sweep_id": sweep_id,
            "seed": seed,
            "config": config,
            "identity": identity,
            "case_id": case_id,
            "code_version": code_version(),
            "libraries": library_versions(),
            "host": host_name(),
            "created_at": created_at,
            "run_ids": run_ids,
            "rows": rows,
            "sizes": sizes,
            "sha256": checksums,
            "timings_s": {"simulate": round(simulate_s, 6), "write": round(write_s, 6)},
            "warnings": warnings or [],
        }
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True))
        _fsync_file(tmp / MANIFEST)
        _fsync_dir(tmp)
        try:
            os.rename(tmp, final)
        except OSError:
            # another writer completed the same batch first: keep theirs
            if (final / MANIFEST).is_file():
                shutil.rmtree(tmp, ignore_errors=True)
                theirs = existing_batch(data_dir, batch_id)
                if theirs is not None:
                    return theirs
            raise
        _fsync_dir(root)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return _info(final, manifest, cached=False)


# columns whose min/max statistics help DuckDB skip row groups; the rest cost time only
_STATISTICS = ["run_id", "t", "veh_id", "kind", "source", "link"]
# floats with few distinct values (times; link starts in the macro links table) go to
# dictionaries, the other floats to byte-stream-split


def write_parquet(table: pa.Table, path: Path, *, schema: pa.Schema | None = None) -> None:
    """Parquet tuned for event logs: zstd, dictionary strings and times, byte-stream-split
    floats (steps at about 5 bytes per row with the micro model's quantized values).

    Times (``t``; ``x`` of the macro links table) go to a dictionary only when few of them
    differ (a simulator's steps repeat each step's time for every vehicle); an imported
    controller log's times nearly all differ, and a dictionary of them is bigger and slower
    to write than the values themselves.

    ``schema``: the schema readers see, where ``table`` holds some of its string columns as
    dictionaries instead (an imported log builds them so: its texts are few, and Parquet
    writes a dictionary array as it is, without hashing every value). The file then stores
    no Arrow schema of its own, so that a reader sees the Parquet types, which are
    ``schema``'s; a table without such columns is written as it is."""
    decode = schema is not None and _has_dictionaries(table.schema, schema)
    if decode:
        _check_decodes_to(table.schema, schema)
    names = table.column_names
    split = [
        f.name
        for f in table.schema
        if f.type in _FLOAT_TYPES and not (_time_like(f.name, names) and _few_values(table, f.name))
    ]
    pq.write_table(
        table,
        path,
        compression="zstd",
        compression_level=1,
        use_byte_stream_split=split or False,
        use_dictionary=[n for n in names if n not in split],
        write_statistics=[n for n in _STATISTICS if n in names] or False,
        row_group_size=1 << 20,
        store_schema=not decode,
    )


def _has_dictionaries(table_schema: pa.Schema, schema: pa.Schema) -> bool:
    """Whether a column is a dictionary where ``schema`` has no dictionary of that name."""
    plain = {f.name for f in schema if not pa.types.is_dictionary(f.type)}
    return any(pa.types.is_dictionary(f.type) and f.name in plain for f in table_schema)


def _check_decodes_to(table_schema: pa.Schema, schema: pa.Schema) -> None:
    """``table_schema`` is ``schema`` with some columns dictionary-encoded, else ValueError."""
    ok = table_schema.names == schema.names and all(
        got.nullable == want.nullable
        and (got.type == want.type or (pa.types.is_dictionary(got.type)
                                       and got.type.value_type == want.type))
        for got, want in zip(table_schema, schema, strict=True)
    )  # fmt: skip
    if not ok:
        raise ValueError(f"a table of schema {table_schema} is not one of {schema}")


# a float column goes to a dictionary when at most this share of its first rows (a bounded
# sample, so that writing a big steps table does not count all its values) are distinct
FEW_VALUES_SHARE = 0.25
FEW_VALUES_SAMPLE_ROWS = 1 << 16


def _time_like(name: str, names: list[str]) -> bool:
    return name == "t" or (name == "x" and "link" in names)


def _few_values(table: pa.Table, name: str) -> bool:
    sample = table.column(name).slice(0, FEW_VALUES_SAMPLE_ROWS)
    n = len(sample)
    return n == 0 or pc.count_distinct(sample).as_py() <= FEW_VALUES_SHARE * n


# runs.parquet holds RUNS_SCHEMA less the time it was written, which only the manifest
# records (the index puts it back, pipeline.store.index): so every Parquet file of a batch
# is a pure function of its config, code and sweep, byte for byte
STORED_RUNS_SCHEMA = pa.schema([f for f in RUNS_SCHEMA if f.name != "created_at"])


def _stored_runs(
    runs: pa.Table,
    batch_id: str,
    case_id: str,
    sweep_id: str | None,
    created_at: str,
    warnings: list[str],
) -> pa.Table:
    """A simulator's runs with the columns the store adds (RUNS_SCHEMA, as the views see
    them); ``write_batch`` stores them without ``created_at``."""
    n = runs.num_rows
    columns = {name: runs.column(name) for name in runs.column_names}
    columns["batch_id"] = pa.array([batch_id] * n, pa.string())
    columns["case_id"] = pa.array([case_id] * n, pa.string())
    columns["sweep_id"] = pa.array([sweep_id] * n, pa.string())
    columns["created_at"] = pa.array([created_at] * n, pa.string())
    columns["code_version"] = pa.array([code_version()] * n, pa.string())
    text = "; ".join(warnings) if warnings else None
    columns["warnings"] = pa.array([text] * n, pa.string())
    return pa.table({f.name: columns[f.name] for f in RUNS_SCHEMA}, schema=RUNS_SCHEMA)


def fsync_enabled() -> bool:
    """False when ``ACCLAB_FSYNC=0``: no fsync at all, for throwaway stores (the test suite
    sets it). A batch still appears whole or not at all when a process dies (the rename is
    atomic, the page cache survives); only a power loss or an OS crash could then leave a
    batch half on disk, which the next read's verification sets aside."""
    return os.environ.get("ACCLAB_FSYNC", "1") != "0"


def _fsync_file(path: Path) -> None:
    if not fsync_enabled():
        return
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    if not fsync_enabled():
        return
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems do not sync directories; the rename is still atomic
    finally:
        os.close(fd)


def parse_tmp_name(name: str) -> tuple[str, int] | None:
    """(host, pid) of a temporary name ``.tmp-<id>-<host>-<pid>-<n>``; None if not one."""
    parts = name.rsplit("-", 3)
    if len(parts) != 4 or not parts[0].startswith(".tmp"):
        return None
    try:
        return parts[1], int(parts[2])
    except ValueError:
        return None


def remove_stale_tmp(root: Path, *, now: float | None = None) -> list[Path]:
    """Remove temporary batch directories that nobody will finish: this host's whose process
    is gone, and anyone's older than ``STALE_TMP_AGE_S``. Returns what was removed."""
    now = time.time() if now is None else now
    me = host_name()
    removed = []
    for p in root.glob(".tmp-*"):
        owner = parse_tmp_name(p.name)
        try:
            age_s = now - p.stat().st_mtime
        except OSError:
            continue
        if owner is None:
            mine_and_dead = False
        else:
            host, pid = owner
            mine_and_dead = host == me and pid != os.getpid() and not pid_alive(pid)
        if mine_and_dead or age_s > STALE_TMP_AGE_S:
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def pid_alive(pid: int) -> bool:
    """Whether a process of this host with this pid exists and has not exited. A zombie
    (exited, its status not yet collected by its parent) counts as gone: a killed sweep's
    workers are orphans, and where PID 1 never collects orphans (some containers) they stay
    zombies for ever, which would keep their temporary batches from being removed."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:  # gone meanwhile, or a system without /proc
        return not Path("/proc/self/stat").exists()
    except OSError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def require_writable(data_dir: Path) -> None:
    """One line unless a file can be created in the store (or, before it exists, in its
    nearest existing ancestor). Called just before something must be computed and written
    (a batch, a sweep's batches): a command answered wholly from the store never needs it,
    so a read-only store still answers. Probes with a temporary file: as root, permission
    bits never refuse, a read-only file system or an immutable directory does."""
    root = store_root(data_dir)
    nearest = root
    while not nearest.exists():
        nearest = nearest.parent
    try:
        fd, probe = tempfile.mkstemp(prefix=".acclab-probe.", suffix=".tmp", dir=nearest)
    except OSError:
        raise AcclabError(f"cannot write the store {root}: {nearest} is not writable") from None
    os.close(fd)
    os.unlink(probe)


def require_data_dir(data_dir: Path) -> None:
    path = Path(data_dir)
    if path.exists() and not path.is_dir():
        raise AcclabError(f"data directory {path.resolve()} is not a directory")
    if not path.is_dir():
        raise AcclabError(
            f"no data directory at {path.resolve()} (run a simulation first, or point acclab "
            "at a store with --data-dir or ACCLAB_DATA)"
        )


class SweepRecord(BaseModel):
    """What a ``sweeps/sweep-*.json`` must hold before its batch list is used."""

    model_config = ConfigDict(extra="allow", strict=True)
    sweep_id: str
    batch_ids: list[str]


def sweep_batches(data_dir: Path) -> list[tuple[str, str]]:
    """(sweep_id, batch_id) for every sweep manifest in the store; a damaged one lists
    nothing (its batches stay readable) and is named in one line."""
    folder = store_root(data_dir) / SWEEPS_DIR
    if not folder.is_dir():
        return []
    pairs = []
    for path in sorted(folder.glob("sweep-*.json")):
        try:
            body = SweepRecord.model_validate_json(path.read_bytes())
        except (OSError, ValueError) as exc:
            why = one_line(exc) if isinstance(exc, ValidationError) else type(exc).__name__
            say(f"sweep record {path.name} is damaged ({why}); ignored", once=True)
            continue
        pairs.extend((body.sweep_id, b) for b in body.batch_ids)
    return pairs


def prune(data_dir: Path, batch_ids: list[str]) -> int:
    """Delete the given batch directories (``acclab prune``); returns how many were removed."""
    n = 0
    for batch_id in batch_ids:
        path = batch_path(data_dir, batch_id)
        if path.is_dir():
            shutil.rmtree(path)
            n += 1
    _fsync_dir(store_root(data_dir))
    return n
