"""Catalog open and query times at 10, 1000 and 10 000 batches (issue: the store holds up).

Builds synthetic stores from one real micro batch: each further batch is a copy whose
``runs.parquet``, ``events.parquet`` and manifest name a new batch and run (the steps files
are hard links of the template's, which the catalog reads as separate files). Prints, per store
size: the first open (which builds the index: every manifest and Parquet footer read once),
a cached open plus ``select count(*) from runs``, the same for a query over one batch's
events, and the ratio to the 10-batch store.

    python benchmarks/catalog.py            # 10, 1000, 10000 batches
    python benchmarks/catalog.py --smoke    # 10 and 100 batches, seconds
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.run.runner import build_config, ensure_batch
from pipeline.sql.catalog import open_catalog
from pipeline.store import store


def build_store(data_dir: Path, n_batches: int) -> int:
    """Write ``n_batches`` batches of one run each; return the events rows of one batch
    (read from the template's Parquet footer, not through the catalog)."""
    config = build_config("micro", {"n_vehicles": 5, "duration_s": 2.0, "record_every": 10})
    template = ensure_batch(data_dir, "micro", config)
    manifest = store.read_manifest(template.path)
    runs = pq.read_table(template.path / "runs.parquet")
    events = pq.read_table(template.path / "events.parquet")
    root = store.store_root(data_dir)
    for i in range(1, n_batches):
        batch_id = f"{template.batch_id}x{i:05d}"
        run_id = f"{batch_id}-r000"
        target = root / batch_id
        target.mkdir()
        os.link(template.path / "steps.parquet", target / "steps.parquet")
        table = runs.set_column(0, "run_id", pa.array([run_id], pa.string()))
        table = table.set_column(1, "batch_id", pa.array([batch_id], pa.string()))
        store.write_parquet(table, target / "runs.parquet")
        # the events name the copy's run (a hard link would name the template's, and a
        # query over one copy's events would find none)
        col = events.schema.get_field_index("run_id")
        renamed = pa.array([run_id] * events.num_rows, events.schema.field(col).type)
        store.write_parquet(events.set_column(col, "run_id", renamed), target / "events.parquet")
        body = dict(manifest, batch_id=batch_id, run_ids=[run_id])
        sizes = {n: (target / n).stat().st_size for n in ("runs.parquet", "events.parquet")}
        body["sizes"] = dict(body["sizes"], **sizes)
        (target / "manifest.json").write_text(json.dumps(body))
    return events.num_rows


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def measure(n_batches: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="acclab-catalog-") as tmp:
        data_dir = Path(tmp)
        start = time.perf_counter()
        events_per_batch = build_store(data_dir, n_batches)
        build_s = time.perf_counter() - start
        counted: dict[str, int] = {}

        def count() -> None:
            con = open_catalog(data_dir, notice=None)
            counted["runs"] = con.execute("select count(*) from runs").fetchone()[0]

        first_s = timed(count)
        cached_s = min(timed(count) for _ in range(3))
        some = sorted(p.name for p in store.batch_dirs(data_dir))[n_batches // 2]

        def one_batch() -> None:
            con = open_catalog(data_dir, where=f"batch_id = '{some}'", notice=None)
            counted["events"] = con.execute("select count(*) from events").fetchone()[0]

        selected_s = min(timed(one_batch) for _ in range(3))
        shutil.rmtree(data_dir / "store" / ".index", ignore_errors=True)
        return {
            "batches": n_batches,
            "build_s": build_s,
            "first_open_s": first_s,
            "open_count_s": cached_s,
            "open_one_batch_events_s": selected_s,
            "runs_counted": counted["runs"],
            "events_counted": counted["events"],
            "events_written": events_per_batch,
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="small stores only (seconds)")
    args = parser.parse_args()
    sizes = (10, 100) if args.smoke else (10, 1000, 10000)
    rows = [measure(n) for n in sizes]
    base = rows[0]["open_count_s"]
    # the counts check the store read back: one run per batch, and one batch's events are
    # the rows its Parquet file holds (the test of --smoke compares them)
    print(
        f"{'batches':>8} {'first open':>11} {'open+count':>11} {'x 10-batch':>11} {'one batch':>10}"
        f" {'runs':>6} {'events (written)':>17}"
    )
    for r in rows:
        print(
            f"{r['batches']:>8} {r['first_open_s']:>10.3f}s {r['open_count_s']:>10.3f}s "
            f"{r['open_count_s'] / base:>11.2f} {r['open_one_batch_events_s']:>9.3f}s"
            f" {r['runs_counted']:>6} {r['events_counted']:>6} ({r['events_written']})"
        )


if __name__ == "__main__":
    main()
