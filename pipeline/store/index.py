"""The store's index: one row per batch and the runs of every batch, cached on disk.

Opening the catalog must not cost a file read per batch: at 10 000 batches that is seconds.
The index keeps, in ``store/.index/``, what the catalog needs to know about each batch
(simulator, identity parts, case, the sizes and modification times of its files as
verified, row counts) and the rows of every batch's ``runs.parquet``, as two Arrow IPC files
read through a memory map (no copy, no decoding). On open, the store directory is listed:
a batch that is new to the index is verified in full (``pipeline.store.verify_batch``) and
added, a batch that is gone is dropped; the others are taken from the index as they are.
Their files are checked again (stat against what was verified) just before a query first
reads them (:func:`check_batches`, called by the catalog), so that opening the catalog costs
a directory listing and a trivial query costs nothing per batch. Batch directories are
immutable once renamed into place, so a size or mtime change means damage.

The index is a cache: deleting ``.index/`` only costs one slower open; a store that cannot
be written (read-only) is indexed in memory every time. Writes are atomic (temporary file,
rename), so concurrent readers never see half an index.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict

from eventlog.identity import current_code
from eventlog.schema import RUNS_SCHEMA
from pipeline.errors import one_line
from pipeline.store import store

INDEX_DIR = ".index"
# An optional observer of a long index build: (batches verified, batches to verify). The CLI
# draws a progress bar with it when a big store is opened for the first time.
PROGRESS: Any = None
PROGRESS_MIN_BATCHES = 200
TABLES = ("runs", "steps", "events", "links")
FORMAT = 3  # bump when the index layout changes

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
        return _files(self.files_json)

    @property
    def tables(self) -> tuple[str, ...]:
        """The Parquet tables it holds."""
        return tuple(t for t in self.files if t in TABLES)


@dataclass
class StoreState:
    """The verified batches of a store (one row each, ``table``) and their runs."""

    root: Path
    table: pa.Table = field(default_factory=lambda: BATCHES_SCHEMA.empty_table())
    current_mask: pa.Array = field(default_factory=lambda: pa.array([], pa.bool_()))
    runs: pa.Table = field(default_factory=lambda: RUNS_SCHEMA.empty_table())
    quarantined: list[tuple[str, str]] = field(default_factory=list)  # (batch_id, reason)

    @property
    def n_batches(self) -> int:
        return self.table.num_rows

    @property
    def n_stale(self) -> int:
        return self.table.num_rows - pc.sum(self.current_mask).as_py() if self.n_batches else 0

    def ids(self, *, current: bool | None = None) -> pa.Array:
        """Batch ids: all, the current ones (``current=True``) or the stale ones."""
        column = self.table.column("batch_id").combine_chunks()
        if current is None:
            return column
        mask = self.current_mask if current else pc.invert(self.current_mask)
        return column.filter(mask)

    def batches_of(self, ids: pa.Array | list[str]) -> list[Batch]:
        """Batch objects for these ids (in the index's order)."""
        wanted = pa.array(ids, pa.string()) if isinstance(ids, list) else ids
        mask = pc.is_in(self.table.column("batch_id"), value_set=wanted)
        rows = self.table.filter(mask)
        current = self.current_mask.filter(mask).to_pylist()
        return [
            Batch(bid, self.root, sim or "", case, cur, files)
            for bid, sim, case, files, cur in zip(
                rows.column("batch_id").to_pylist(), rows.column("simulator").to_pylist(),
                rows.column("case_id").to_pylist(), rows.column("files").to_pylist(), current,
                strict=True,
            )
        ]  # fmt: skip

    @property
    def batches(self) -> list[Batch]:
        return self.batches_of(self.ids())

    @property
    def current(self) -> list[Batch]:
        return self.batches_of(self.ids(current=True))

    @property
    def stale(self) -> list[Batch]:
        return self.batches_of(self.ids(current=False))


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


class IndexMeta(BaseModel):
    """``.index/index.json``: validated before the Arrow files it describes are used."""

    model_config = ConfigDict(extra="forbid", strict=True)
    format: int
    batches: int


def _files(text: str) -> dict[str, list[int]]:
    """A ``files`` cell of the index; {} (stat never matches: verified again) if garbled."""
    try:
        files = json.loads(text)
    except (TypeError, ValueError):
        return {}
    return files if isinstance(files, dict) else {}


def _load_cache(root: Path) -> tuple[pa.Table | None, pa.Table | None]:
    """(batches, runs) of the index, memory-mapped; (None, None) when there is none or it
    does not validate (meta, schemas, one row per batch, runs only of listed batches):
    the index is a cache, so a damaged one is rebuilt from the batches."""
    folder = root / INDEX_DIR
    try:
        raw = (folder / "index.json").read_bytes()
    except OSError:
        return None, None  # no index yet
    try:
        meta = IndexMeta.model_validate_json(raw)
    except ValueError as exc:
        return _damaged_index(one_line(exc))
    if meta.format != FORMAT:
        return None, None  # another layout: rebuilt quietly
    try:
        batches = pa.ipc.open_file(pa.memory_map(str(folder / "batches.arrow"))).read_all()
        runs = pa.ipc.open_file(pa.memory_map(str(folder / "runs.arrow"))).read_all()
    except Exception as exc:  # missing or unreadable Arrow files
        return _damaged_index(f"{type(exc).__name__}")
    if runs.schema != RUNS_SCHEMA or batches.schema != BATCHES_SCHEMA:
        return _damaged_index("its tables do not have the index's schema")
    ids = batches.column("batch_id")
    if batches.num_rows != meta.batches or pc.count_distinct(ids).as_py() != batches.num_rows:
        return _damaged_index("its batch list does not match index.json")
    if runs.num_rows and not pc.all(pc.is_in(runs.column("batch_id"), value_set=ids)).as_py():
        return _damaged_index("it lists runs of batches it does not hold")
    return batches, runs


def _damaged_index(why: str) -> tuple[None, None]:
    store.say(f"the store's index is damaged ({why}); rebuilt from the batches", once=True)
    return None, None


def _save_cache(root: Path, batches: pa.Table, runs: pa.Table) -> None:
    folder = root / INDEX_DIR
    try:
        folder.mkdir(exist_ok=True)
        suffix = f".tmp-{store.host_name()}-{os.getpid()}"
        for name, table in (("batches.arrow", batches), ("runs.arrow", runs)):
            tmp = folder / (name + suffix)
            with pa.OSFile(str(tmp), "wb") as sink, pa.ipc.new_file(sink, table.schema) as w:
                w.write_table(table)
            os.replace(tmp, folder / name)
        tmp = folder / ("index.json" + suffix)
        tmp.write_text(json.dumps({"format": FORMAT, "batches": batches.num_rows}))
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


def _conformed_runs(runs: pa.Table, batch_id: str, created_at: str | None = None) -> pa.Table:
    """A batch's runs in today's RUNS_SCHEMA. ``created_at`` comes from the manifest
    (runs.parquet no longer holds it, so that its bytes depend on the config alone; older
    files that hold it keep theirs). Batches written before ``case_id`` and ``warnings``
    existed get ``case_id`` = their batch id (nothing else is known to share their case) and
    no warnings; they carry no identity, so they are stale anyway."""
    n = runs.num_rows
    columns = []
    for f in RUNS_SCHEMA:
        if f.name in runs.column_names:
            columns.append(runs.column(f.name).cast(f.type))
        elif f.name == "case_id":
            columns.append(pa.array([batch_id] * n, pa.string()))
        elif f.name == "created_at":
            columns.append(pa.array([created_at or ""] * n, pa.string()))
        else:
            columns.append(pa.nulls(n, f.type))
    return pa.Table.from_arrays(columns, schema=RUNS_SCHEMA)


def _verify_new(
    data_dir: Path, path: Path, files: dict
) -> tuple[dict | None, pa.Table | None, str | None]:
    """Read and verify a batch the index does not know: (index row, runs, problem)."""
    try:
        manifest = store.read_manifest(path)
    except store.ManifestError as exc:
        return None, None, str(exc)
    problem = store.verify_batch(path, manifest)
    if problem is None and manifest.get("batch_id") != path.name:
        problem = f"the manifest names batch {manifest.get('batch_id')!r}"
    if problem is not None:
        return None, None, problem
    try:
        runs = _conformed_runs(
            pq.read_table(path / "runs.parquet"), path.name, manifest.get("created_at")
        )
    except Exception as exc:
        return None, None, f"runs.parquet does not fit the runs schema ({type(exc).__name__})"
    return _index_row(path, manifest, files), runs, None


def _set_aside(data_dir: Path, path: Path, problem: str, state: StoreState) -> None:
    store.set_aside(data_dir, path, problem)  # one line; a read-only store: skipped each time
    state.quarantined.append((path.name, problem))


def scan(data_dir: Path, *, check_files: bool = True) -> StoreState:
    """List, verify and classify every batch of the store; quarantine the ones that fail.
    Uses and refreshes the on-disk index.

    A batch new to the index is verified in full (manifest, sizes, footer row counts).
    ``check_files``: also stat every known batch's files against what was verified (the
    catalog skips this at open and checks just the batches a query reads, with
    :func:`check_batches`, so that opening 10 000 batches costs a directory listing)."""
    root = store.store_root(data_dir)
    state = StoreState(root)
    if not root.is_dir():
        return state
    cached, cached_runs = _load_cache(root)
    with os.scandir(root) as entries:
        names = {e.name for e in entries if not e.name.startswith(".")} - store.RESERVED
    cached_ids = cached.column("batch_id").to_pylist() if cached is not None else []
    known = set(cached_ids)
    keep = [b for b in cached_ids if b in names]
    if check_files and keep:
        files_of = dict(zip(cached_ids, cached.column("files").to_pylist(), strict=True))
        damaged = []
        for name in keep:
            path_s = f"{root}/{name}"
            if not os.path.isfile(f"{path_s}/{store.MANIFEST}"):
                damaged.append((name, "manifest.json is missing"))
            elif _stat_files(path_s) != _files(files_of[name]):
                problem = store.verify_batch(root / name)
                if problem:
                    damaged.append((name, problem))
        for name, problem in damaged:
            _set_aside(data_dir, root / name, problem, state)
        gone = {name for name, _ in damaged}
        keep = [b for b in keep if b not in gone]
    new_names = sorted(n for n in names - known if (root / n).is_dir())
    report = PROGRESS if PROGRESS is not None and len(new_names) >= PROGRESS_MIN_BATCHES else None
    rows: list[dict] = []
    new_runs: list[pa.Table] = []
    for i, name in enumerate(new_names):
        if report is not None and ((i + 1) % 50 == 0 or i + 1 == len(new_names)):
            report(i + 1, len(new_names))
        path_s = f"{root}/{name}"
        if not os.path.isfile(f"{path_s}/{store.MANIFEST}"):
            continue  # being written by hand, or a foreign copy: never read, never blocks
        row, runs, problem = _verify_new(data_dir, root / name, _stat_files(path_s))
        if problem is not None:
            _set_aside(data_dir, root / name, problem, state)
            continue
        rows.append(row)
        new_runs.append(runs)
    if cached is None:
        table, runs_all = BATCHES_SCHEMA.empty_table(), RUNS_SCHEMA.empty_table()
    else:
        table, runs_all = cached, cached_runs
    changed = cached is None or bool(rows) or len(keep) != len(cached_ids)
    if len(keep) != len(cached_ids):
        keep_set = pa.array(keep, pa.string())
        table = table.filter(pc.is_in(table.column("batch_id"), value_set=keep_set))
        runs_all = runs_all.filter(pc.is_in(runs_all.column("batch_id"), value_set=keep_set))
    if rows:
        table = pa.concat_tables([table, pa.Table.from_pylist(rows, schema=BATCHES_SCHEMA)])
        runs_all = pa.concat_tables([runs_all, *new_runs])
    if changed:
        table, runs_all = table.combine_chunks(), runs_all.combine_chunks()
        _save_cache(root, table, runs_all)
    state.table, state.runs = table, runs_all
    state.current_mask = _current_mask(table)
    return state


def _current_mask(table: pa.Table) -> pa.Array:
    """True for the batches whose code and engine are what is installed now."""
    if table.num_rows == 0:
        return pa.array([], pa.bool_())
    sims = table.column("simulator")
    mask = pa.array([False] * table.num_rows)
    for sim in pc.unique(sims).to_pylist():
        now = current_code(sim or "")
        this = pc.and_(
            pc.and_(pc.equal(sims, sim), pc.equal(table.column("code"), now["code"])),
            pc.equal(pc.fill_null(table.column("engine"), ""), now["engine"]),
        )
        mask = pc.or_(mask, pc.fill_null(this, False))
    return mask.combine_chunks() if isinstance(mask, pa.ChunkedArray) else mask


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
            store.set_aside(data_dir, batch.path, bad[-1][1])
            continue
        if _stat_files(path_s) == batch.files:
            good.append(batch)
            continue
        problem = store.verify_batch(batch.path)
        if problem is None:
            good.append(batch)  # touched but intact (the index refreshes at the next scan)
            continue
        bad.append((batch.batch_id, problem))
        store.set_aside(data_dir, batch.path, problem)
    return good, bad
