"""The store's index: one row per batch and the runs of every batch, cached on disk.

Opening the catalog must not cost a file read per batch per view: at 10 000 batches that is
seconds. The index keeps, in ``store/.index/``, what the catalog needs to know about each
batch (simulator, identity parts, case, file sizes and modification times, row counts) and
the rows of every batch's ``runs.parquet``, in two Parquet files. On open, the store
directory is listed and every batch's files are stat-ed (sizes and mtimes must still be the
ones verified); only batches that are new or changed since the index was written have their
manifest read and their Parquet footers checked (``pipeline.store.verify_batch``). Batch
directories are immutable once renamed into place, so a size or mtime change means damage.

The index is a cache: deleting ``.index/`` only costs one slower open; a store that cannot
be written (read-only) is indexed in memory every time. Writes are atomic (temporary file,
fsync, rename), so concurrent readers never see half an index.
"""

from __future__ import annotations

import contextlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from pipeline import store
from simulators.common import current_code
from simulators.schema import RUNS_SCHEMA

INDEX_DIR = ".index"
# An optional observer of a long index build: (batches verified, batches to verify). The CLI
# draws a progress bar with it when a big store is opened for the first time.
PROGRESS: Any = None
PROGRESS_MIN_BATCHES = 200
TABLES = ("runs", "steps", "events", "links")
FORMAT = 2  # bump when the index layout changes

BATCHES_SCHEMA = pa.schema(
    [
        pa.field("batch_id", pa.string(), nullable=False),
        pa.field("simulator", pa.string()),
        pa.field("case_id", pa.string()),
        pa.field("code", pa.string()),
        pa.field("engine", pa.string()),
        pa.field("sweep_id", pa.string()),
        pa.field("created_at", pa.string()),
        pa.field("code_version", pa.string()),
        pa.field("n_runs", pa.int64()),
        pa.field("files", pa.string()),  # JSON {table: [size, mtime_ns]}
        pa.field("rows", pa.string()),  # JSON {table: rows}
    ]
)


@dataclass(frozen=True)
class Batch:
    """What the catalog knows of one verified batch."""

    batch_id: str
    root: Path  # the store directory
    simulator: str
    case_id: str | None
    current: bool
    files_json: str  # {table or "manifest": [size, mtime_ns]} as verified

    @property
    def path(self) -> Path:
        return self.root / self.batch_id

    @property
    def files(self) -> dict[str, list[int]]:
        return json.loads(self.files_json)

    @property
    def tables(self) -> tuple[str, ...]:
        """The Parquet tables it holds."""
        return tuple(t for t in self.files if t in TABLES)


@dataclass
class StoreState:
    """The verified batches of a store, current and stale, plus their runs."""

    batches: list[Batch] = field(default_factory=list)
    runs: pa.Table = field(default_factory=lambda: RUNS_SCHEMA.empty_table())
    quarantined: list[tuple[str, str]] = field(default_factory=list)  # (batch_id, reason)

    @property
    def current(self) -> list[Batch]:
        return [b for b in self.batches if b.current]

    @property
    def stale(self) -> list[Batch]:
        return [b for b in self.batches if not b.current]


def _stat_files(path: str) -> dict[str, list[int]]:
    """{table: [size, mtime_ns]} of a batch directory's Parquet files (plain strings: this
    runs once per batch on every open)."""
    out = {}
    for table in TABLES:
        try:
            st = os.stat(f"{path}/{table}.parquet")
        except FileNotFoundError:
            continue
        out[table] = [st.st_size, st.st_mtime_ns]
    try:
        st = os.stat(f"{path}/{store.MANIFEST}")
        out["manifest"] = [st.st_size, st.st_mtime_ns]
    except FileNotFoundError:
        out["manifest"] = [-1, -1]
    return out


def _load_cache(root: Path) -> tuple[dict[str, dict], pa.Table | None]:
    folder = root / INDEX_DIR
    try:
        meta = json.loads((folder / "index.json").read_text())
        if meta.get("format") != FORMAT:
            return {}, None
        batches = pq.read_table(folder / "batches.parquet")
        runs = pq.read_table(folder / "runs.parquet")
    except Exception:  # no cache, or a damaged one: rebuild
        return {}, None
    if runs.schema != RUNS_SCHEMA:
        return {}, None
    names = batches.column_names
    columns = [batches.column(n).to_pylist() for n in names]
    rows = (dict(zip(names, values, strict=True)) for values in zip(*columns, strict=True))
    return {row["batch_id"]: row for row in rows}, runs


def _save_cache(root: Path, rows: list[dict], runs: pa.Table) -> None:
    folder = root / INDEX_DIR
    try:
        folder.mkdir(exist_ok=True)
        suffix = f".tmp-{store.host_name()}-{os.getpid()}"
        for name, table in (
            ("batches.parquet", pa.Table.from_pylist(rows, schema=BATCHES_SCHEMA)),
            ("runs.parquet", runs),
        ):
            tmp = folder / (name + suffix)
            pq.write_table(table, tmp, compression="zstd")
            os.replace(tmp, folder / name)
        tmp = folder / ("index.json" + suffix)
        tmp.write_text(json.dumps({"format": FORMAT, "batches": len(rows)}))
        os.replace(tmp, folder / "index.json")
    except OSError:
        return  # a read-only store is indexed in memory each time


def _index_row(path: Path, manifest: dict, files: dict[str, list[int]]) -> dict:
    identity = manifest.get("identity") or {}
    return {
        "batch_id": path.name,
        "simulator": manifest.get("simulator"),
        "case_id": manifest.get("case_id"),
        "code": identity.get("code"),
        "engine": identity.get("engine", ""),
        "sweep_id": manifest.get("sweep_id"),
        "created_at": manifest.get("created_at"),
        "code_version": manifest.get("code_version"),
        "n_runs": len(manifest.get("run_ids", [])),
        "files": json.dumps(files, sort_keys=True),
        "rows": json.dumps(manifest.get("rows", {}), sort_keys=True),
    }


def _conformed_runs(runs: pa.Table, batch_id: str) -> pa.Table:
    """A batch's runs in today's RUNS_SCHEMA. Batches written before ``case_id`` and
    ``warnings`` existed get ``case_id`` = their batch id (nothing else is known to share
    their case) and no warnings; they carry no identity, so they are stale anyway."""
    n = runs.num_rows
    columns = []
    for f in RUNS_SCHEMA:
        if f.name in runs.column_names:
            columns.append(runs.column(f.name).cast(f.type))
        elif f.name == "case_id":
            columns.append(pa.array([batch_id] * n, pa.string()))
        else:
            columns.append(pa.nulls(n, f.type))
    return pa.Table.from_arrays(columns, schema=RUNS_SCHEMA)


def _verify_new(
    data_dir: Path, path: Path, files: dict
) -> tuple[dict | None, pa.Table | None, str | None]:
    """Read and verify a batch the index does not know: (index row, runs, problem)."""
    try:
        manifest = store.read_manifest(path)
    except (OSError, ValueError):
        return None, None, "manifest unreadable"
    problem = store.verify_batch(path, manifest)
    if problem is None and manifest.get("batch_id") != path.name:
        problem = f"the manifest names batch {manifest.get('batch_id')!r}"
    if problem is not None:
        return None, None, problem
    try:
        runs = _conformed_runs(pq.read_table(path / "runs.parquet"), path.name)
    except Exception as exc:
        return None, None, f"runs.parquet does not fit the runs schema ({type(exc).__name__})"
    return _index_row(path, manifest, files), runs, None


def _set_aside(data_dir: Path, path: Path, problem: str, state: StoreState) -> None:
    with contextlib.suppress(OSError):  # read-only store: skipped each time instead
        store.quarantine(data_dir, path, problem)
    state.quarantined.append((path.name, problem))


def scan(data_dir: Path, *, check_files: bool = True) -> StoreState:
    """List, verify and classify every batch of the store; quarantine the ones that fail.
    Uses and refreshes the on-disk index.

    A batch new to the index is verified in full (manifest, sizes, footer row counts).
    ``check_files``: also stat every known batch's files against what was verified (the
    catalog skips this at open and checks just the batches a query reads, with
    :func:`check_batches`, so that opening 10 000 batches costs a directory listing)."""
    root = store.store_root(data_dir)
    state = StoreState()
    if not root.is_dir():
        return state
    cached, cached_runs = _load_cache(root)
    rows: list[dict] = []
    new_runs: list[pa.Table] = []
    kept_ids: set[str] = set()
    changed = False
    with os.scandir(root) as entries:
        names = sorted(
            e.name for e in entries
            if not e.name.startswith(".") and e.name not in store.RESERVED and e.is_dir()
        )  # fmt: skip
    unknown = sum(1 for name in names if name not in cached)
    report = PROGRESS if PROGRESS is not None and unknown >= PROGRESS_MIN_BATCHES else None
    verified = 0
    for name in names:
        row = cached.get(name)
        if row is None and report is not None:
            verified += 1
            if verified % 50 == 0 or verified == unknown:
                report(verified, unknown)
        if row is not None and not check_files:
            rows.append(row)
            kept_ids.add(name)
            continue
        path_s = f"{root}/{name}"
        if not os.path.isfile(f"{path_s}/{store.MANIFEST}"):
            continue  # being written by hand, or a foreign copy: never read, never blocks
        files = _stat_files(path_s)
        if row is not None and json.loads(row["files"]) == files:
            rows.append(row)
            kept_ids.add(name)
            continue
        changed = True
        row, runs, problem = _verify_new(data_dir, root / name, files)
        if problem is not None:
            _set_aside(data_dir, root / name, problem, state)
            continue
        rows.append(row)
        new_runs.append(runs)
    if cached_runs is not None and len(kept_ids) != len(cached):
        changed = True  # batches were removed
    parts = []
    if cached_runs is not None and kept_ids:
        if len(kept_ids) == len(cached):
            parts.append(cached_runs)  # nothing removed: no filter over 10 000 batches
        else:
            keep = pa.array(sorted(kept_ids))
            parts.append(cached_runs.filter(pc.is_in(cached_runs["batch_id"], value_set=keep)))
    parts.extend(new_runs)
    runs_all = pa.concat_tables(parts) if parts else RUNS_SCHEMA.empty_table()
    if changed or cached_runs is None:
        _save_cache(root, rows, runs_all)
    now: dict[str, dict[str, str]] = {}
    for row in rows:
        sim = row["simulator"] or ""
        if sim not in now:
            now[sim] = current_code(sim)
        current = row["code"] == now[sim]["code"] and (row["engine"] or "") == now[sim]["engine"]
        state.batches.append(
            Batch(row["batch_id"], root, sim, row["case_id"], current, row["files"])
        )
    state.runs = runs_all
    return state


def check_batches(
    data_dir: Path, batches: list[Batch]
) -> tuple[list[Batch], list[tuple[str, str]]]:
    """The batches whose files are still the ones verified (stat: sizes and mtimes; a batch
    whose stat differs is verified again in full), and (batch_id, problem) of the others,
    which are quarantined."""
    good, bad = [], []
    for batch in batches:
        path_s = str(batch.path)
        if not os.path.isfile(f"{path_s}/{store.MANIFEST}"):
            bad.append((batch.batch_id, "manifest.json is missing"))
            _quarantine_quietly(data_dir, batch.path, bad[-1][1])
            continue
        if _stat_files(path_s) == batch.files:
            good.append(batch)
            continue
        problem = store.verify_batch(batch.path)
        if problem is None:
            good.append(batch)  # touched but intact (the index refreshes at the next scan)
            continue
        bad.append((batch.batch_id, problem))
        _quarantine_quietly(data_dir, batch.path, problem)
    return good, bad


def _quarantine_quietly(data_dir: Path, path: Path, problem: str) -> None:
    with contextlib.suppress(OSError):
        store.quarantine(data_dir, path, problem)
