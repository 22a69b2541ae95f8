"""The run store: one directory per batch, written whole or not at all.

Layout: ``<data-dir>/store/<batch_id>/{runs,steps,events[,links]}.parquet`` plus
``manifest.json`` (full config, seed, code version, timings, row counts, SHA-256 of every
file). A batch is written into ``<data-dir>/store/.tmp-<batch_id>-<pid>-<n>/`` and renamed
into place only when every file is on disk, so an interrupted write (kill -9 included)
leaves nothing that the catalog reads; stale temporary directories are removed by the
next write.

Batch ids are deterministic (simulator + digest of the config): the same config is
stored once, and a second request for it is answered from the store.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import itertools
import json
import os
import shutil
import subprocess
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.errors import AcclabError
from simulators.schema import RUNS_SCHEMA, SimulationResult

MANIFEST = "manifest.json"
SWEEPS_DIR = "sweeps"
TABLES = ("runs", "steps", "events", "links")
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


@cache
def code_version() -> str:
    """Package version plus the git commit of the source tree (``-dirty`` if modified)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        base = version("acclab")
    except PackageNotFoundError:
        base = "0+unknown"
    here = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return base
    return f"{base}+g{commit}{'-dirty' if dirty else ''}"


def complete_batches(data_dir: Path) -> list[Path]:
    """Every complete batch directory, sorted by name."""
    root = store_root(data_dir)
    if not root.is_dir():
        return []
    return sorted(
        p for p in root.iterdir() if not p.name.startswith(".") and (p / MANIFEST).is_file()
    )


def batch_path(data_dir: Path, batch_id: str) -> Path:
    return store_root(data_dir) / batch_id


def read_manifest(path: Path) -> dict:
    return json.loads((path / MANIFEST).read_text())


def existing_batch(data_dir: Path, batch_id: str) -> BatchInfo | None:
    path = batch_path(data_dir, batch_id)
    if not (path / MANIFEST).is_file():
        return None
    manifest = read_manifest(path)
    return BatchInfo(
        batch_id=batch_id,
        path=path,
        run_ids=tuple(manifest["run_ids"]),
        rows=manifest["rows"],
        wall_s=manifest["timings_s"]["simulate"],
        cached=True,
        warnings=tuple(manifest.get("warnings", ())),
    )


def write_batch(
    data_dir: Path,
    batch_id: str,
    result: SimulationResult,
    *,
    simulator: str,
    config: dict,
    seed: int,
    sweep_id: str | None,
    simulate_s: float,
    warnings: list[str] | None = None,
) -> BatchInfo:
    """Write ``result`` as batch ``batch_id``; a no-op if that batch is already complete.

    ``warnings`` (e.g. a step too coarse for the models) go into the manifest and into each
    run's ``config_json`` under the key ``warnings``.
    """
    found = existing_batch(data_dir, batch_id)
    if found is not None:
        return found
    root = store_root(data_dir)
    root.mkdir(parents=True, exist_ok=True)
    _remove_stale_tmp(root)
    tmp = root / f".tmp-{batch_id}-{os.getpid()}-{next(_tmp_counter)}"
    tmp.mkdir()
    started = dt.datetime.now(dt.UTC)
    try:
        created_at = started.isoformat(timespec="seconds")
        tables = dict(result.tables())
        tables["runs"] = _stored_runs(
            tables["runs"], batch_id, sweep_id, created_at, warnings or []
        )
        checksums, rows = {}, {}
        for name, table in tables.items():
            file = tmp / f"{name}.parquet"
            write_parquet(table, file)
            checksums[file.name] = _sha256(file)
            rows[name] = table.num_rows
        write_s = (dt.datetime.now(dt.UTC) - started).total_seconds()
        run_ids = tables["runs"].column("run_id").to_pylist()
        manifest = {
            "batch_id": batch_id,
            "simulator": simulator,
            "sweep_id": sweep_id,
            "seed": seed,
            "config": config,
            "code_version": code_version(),
            "created_at": created_at,
            "run_ids": run_ids,
            "rows": rows,
            "sha256": checksums,
            "timings_s": {"simulate": round(simulate_s, 6), "write": round(write_s, 6)},
            "warnings": warnings or [],
        }
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True))
        final = root / batch_id
        try:
            os.rename(tmp, final)
        except OSError:
            # another writer completed the same batch first: keep theirs
            if (final / MANIFEST).is_file():
                shutil.rmtree(tmp, ignore_errors=True)
                return existing_batch(data_dir, batch_id)  # type: ignore[return-value]
            raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return BatchInfo(
        batch_id, final, tuple(run_ids), rows, simulate_s, cached=False,
        warnings=tuple(warnings or ()),
    )  # fmt: skip


# columns whose min/max statistics help DuckDB skip row groups; the rest cost time only
_STATISTICS = ["run_id", "t", "veh_id", "kind", "source", "link"]
# floats with few distinct values (times; link starts in the macro links table) go to
# dictionaries, the other floats to byte-stream-split


def write_parquet(table: pa.Table, path: Path) -> None:
    """Parquet tuned for event logs: zstd, dictionary strings and times, byte-stream-split
    floats (steps at about 5 bytes per row with the micro model's quantized values)."""
    names = table.column_names
    split = [
        f.name
        for f in table.schema
        if f.type in _FLOAT_TYPES and not (f.name == "t" or (f.name == "x" and "link" in names))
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
    )


def _stored_runs(
    runs: pa.Table, batch_id: str, sweep_id: str | None, created_at: str, warnings: list[str]
) -> pa.Table:
    n = runs.num_rows
    columns = {name: runs.column(name) for name in runs.column_names}
    if warnings:
        configs = []
        for text in runs.column("config_json").to_pylist():
            body = json.loads(text)
            body["warnings"] = warnings
            configs.append(json.dumps(body, sort_keys=True, separators=(",", ":")))
        columns["config_json"] = pa.array(configs, pa.string())
    columns["batch_id"] = pa.array([batch_id] * n, pa.string())
    columns["sweep_id"] = pa.array([sweep_id] * n, pa.string())
    columns["created_at"] = pa.array([created_at] * n, pa.string())
    columns["code_version"] = pa.array([code_version()] * n, pa.string())
    return pa.table({f.name: columns[f.name] for f in RUNS_SCHEMA}, schema=RUNS_SCHEMA)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _remove_stale_tmp(root: Path) -> None:
    """Remove temporary batch directories whose writing process is gone."""
    for p in root.glob(".tmp-*"):
        try:
            pid = int(p.name.rsplit("-", 2)[-2])
        except (ValueError, IndexError):
            continue
        if pid == os.getpid() or _alive(pid):
            continue
        shutil.rmtree(p, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def require_data_dir(data_dir: Path) -> None:
    if not Path(data_dir).is_dir():
        raise AcclabError(f"data directory {data_dir} does not exist (run a simulation first)")


def sweep_batches(data_dir: Path) -> list[tuple[str, str]]:
    """(sweep_id, batch_id) for every sweep manifest in the store."""
    folder = store_root(data_dir) / SWEEPS_DIR
    if not folder.is_dir():
        return []
    pairs = []
    for path in sorted(folder.glob("sweep-*.json")):
        body = json.loads(path.read_text())
        pairs.extend((body["sweep_id"], b) for b in body["batch_ids"])
    return pairs
