"""Sweep benchmarks: prints figures, asserts nothing.

    python benchmarks/sweep.py [--skip-steps]

1. micro engine: vehicle-updates per second on one core, batched (100 orderings x 60
   vehicles x 1200 steps, events only), for each model and each engine;
2. `acclab reproduce penetration` (72 cases x 100 orderings + baseline) from the CLI,
   events only, in a fresh data directory: wall seconds;
3. the same with every step logged: wall seconds, step rows, bytes per step row on disk;
4. the throughput, headways and penetration queries over the whole sweep: seconds.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pipeline.analysis import paper
from pipeline.sql.catalog import open_catalog
from simulators.micro import MicroConfig, simulate


def engine_rate(smoke: bool = False) -> None:
    orderings = 1 if smoke else 100
    print(f"## micro engine, one core ({orderings} orderings x 60 vehicles x 1200 steps, "
          "events only)")  # fmt: skip
    for engine in ("numba", "numpy"):
        for model in ("iidm",) if smoke else paper.MODELS:
            config = MicroConfig(model=model, kind="cacc", share=0.5, replicates=orderings,
                                 record_every=0, engine=engine)  # fmt: skip
            simulate(config.model_copy(update={"replicates": 1}))  # load / compile
            best = float("inf")
            for _ in range(3):
                t0 = time.perf_counter()
                simulate(config)
                best = min(best, time.perf_counter() - t0)
            updates = config.replicates * config.n_vehicles * config.n_steps
            print(f"{engine:6s} {model:6s} {updates / best / 1e6:7.1f} M vehicle-updates/s "
                  f"({best:.3f} s per batch)")  # fmt: skip


def cli(data_dir: Path, *args: str) -> float:
    t0 = time.perf_counter()
    subprocess.run(["acclab", "--data-dir", str(data_dir), *args], check=True,
                   stdout=subprocess.DEVNULL)  # fmt: skip
    return time.perf_counter() - t0


def store_bytes(data_dir: Path, name: str) -> int:
    return sum(p.stat().st_size for p in (data_dir / "store").glob(f"*/{name}"))


def queries(data_dir: Path) -> None:
    con = open_catalog(data_dir, notice=None)
    for name in ("throughput", "headways", "penetration"):
        t0 = time.perf_counter()
        n = con.execute(f"select count(*) from {name}").fetchone()[0]
        print(f"query {name:12s} {time.perf_counter() - t0:6.2f} s ({n} rows)")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--skip-steps", action="store_true")
    parser.add_argument("--smoke", action="store_true", help="1 ordering, no steps (seconds)")
    args = parser.parse_args()
    smoke = ("--orderings", "1") if args.smoke else ()
    print(f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {sys.version.split()[0]}")  # fmt: skip
    engine_rate(args.smoke)
    root = Path(tempfile.mkdtemp(prefix="acclab-bench-"))
    try:
        events_dir = root / "events"
        wall = cli(events_dir, "reproduce", "penetration", "--steps", "none", *smoke)
        print(f"\n## reproduce penetration, events only: {wall:.1f} s wall")
        queries(events_dir)
        if not (args.skip_steps or args.smoke):
            steps_dir = root / "steps"
            wall = cli(steps_dir, "reproduce", "penetration", "--steps", "all")
            con = open_catalog(steps_dir)
            rows = con.execute("select count(*) from steps").fetchone()[0]
            size = store_bytes(steps_dir, "steps.parquet")
            print(f"\n## reproduce penetration, every step logged: {wall:.1f} s wall, "
                  f"{rows / 1e6:.0f} M step rows, {size / rows:.1f} bytes per step row, "
                  f"{rows / wall / 1e6:.1f} M rows/s")  # fmt: skip
            queries(steps_dir)
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
