"""acclab against the ``atspm`` package on one big controller log (all ATSPM measures).

The log is the package's bundled sample (tests/fixtures/atspm/sample: one intersection,
two hours, 37 152 events) tiled over ``--devices`` devices and ``--days`` days (device
ids 10000 + i, day k shifted by k days): 27 x 10 tiles are 10.0 M events. Both halves run
as subprocesses of their own, so each one's peak resident memory is its own:

- acclab: ``acclab import hires`` of the tiled Parquet log (a batch per device), then every
  measure through the catalog, each a query of its view (actuations, arrivals_on_green
  with the platoon ratio, yellow_red_actuations, terminations, split_failures, splits,
  cycle_length, hires_saturation);
- atspm 2.6.1 in its own virtual environment beside DuckDB 1 (tests/fixtures/atspm/
  regenerate.py builds it; ``--venv``): load + aggregate of actuations, arrival_on_green,
  platoon_ratio, yellow_red, terminations and split_failures on the same Parquet files.
  Without the environment that half is skipped with a message.

Printed: events, wall and CPU seconds (user + system, all threads: less sensitive to a
shared machine than the wall clock) and peak memory of each half, and the counts both give
(actuations, split-failure cycles, split failures) so a reader sees they did the same work.
Then acclab's time over atspm's: its import + the five measures whose tables atspm
computes too (the target: no slower), its import + all eight, and the eight alone.

    python benchmarks/atspm.py               # 10.0 M events (27 devices x 10 days)
    python benchmarks/atspm.py --smoke       # 2 devices x 1 day, seconds
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "tests" / "fixtures" / "atspm" / "sample"
REFERENCE = ROOT / "tests" / "fixtures" / "atspm" / "regenerate.py"
DEFAULT_VENV = Path.home() / ".cache" / "acclab" / "atspm-venv"
MEASURES = (
    "actuations",
    "arrivals_on_green",
    "yellow_red_actuations",
    "terminations",
    "split_failures",
    "splits",
    "cycle_length",
    "hires_saturation",
)
# the measures whose tables atspm computes too (arrivals_on_green holds its platoon ratio);
# splits, cycle_length and hires_saturation are acclab's own
SHARED_WITH_ATSPM = (
    "actuations",
    "arrivals_on_green",
    "yellow_red_actuations",
    "terminations",
    "split_failures",
)
DAY_US = 86_400_000_000


def tile(out_dir: Path, devices: int, days: int) -> tuple[Path, Path, int]:
    """Write the tiled log and configuration; return their paths and the events count."""
    events = pq.read_table(SAMPLE / "events.parquet")
    config = pq.read_table(SAMPLE / "config.parquet")
    ts = events["TimeStamp"].cast(pa.timestamp("us")).cast(pa.int64()).to_numpy()
    writer = None
    path = out_dir / "events.parquet"
    n = 0
    for k in range(days):
        for d in range(devices):
            part = pa.table(
                {
                    "TimeStamp": pa.array(ts + k * DAY_US, pa.int64()).cast(pa.timestamp("us")),
                    "DeviceId": pa.array(np.full(len(ts), 10_000 + d), pa.int64()),
                    "EventId": events["EventId"],
                    "Parameter": events["Parameter"],
                }
            )
            if writer is None:
                writer = pq.ParquetWriter(path, part.schema, compression="zstd")
            writer.write_table(part)
            n += part.num_rows
    assert writer is not None
    writer.close()
    configs = [
        config.set_column(0, "DeviceId", pa.array([10_000 + d] * config.num_rows, pa.int64()))
        for d in range(devices)
    ]
    config_path = out_dir / "config.parquet"
    pq.write_table(pa.concat_tables(configs), config_path)
    return path, config_path, n


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def acclab_half(events: Path, config: Path, data_dir: Path) -> dict:
    """Inside its own process: import, then every measure; timings and counts."""
    from pipeline.ingest.hires import import_hires
    from pipeline.sql.catalog import open_catalog
    from pipeline.sql.loader import run_metric

    started = time.perf_counter()
    imported = import_hires(data_dir, events, config)
    import_s, import_cpu_s = time.perf_counter() - started, _cpu_s()
    con = open_catalog(data_dir, notice=None)
    times, tables = {}, {}
    for name in MEASURES:
        t0 = time.perf_counter()
        tables[name] = run_metric(con, name)
        times[name] = time.perf_counter() - t0
    sf = tables["split_failures"]
    return {
        "events": imported.n_events,
        "import_s": import_s,
        "import_cpu_s": import_cpu_s,
        "measures_s": times,
        "wall_s": time.perf_counter() - started,
        "cpu_s": _cpu_s(),
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "actuations": pc.sum(tables["actuations"]["actuations"]).as_py(),
        "split_failure_cycles": sf.num_rows,
        "split_failures": pc.sum(sf["split_failure"].cast(pa.int64())).as_py(),
        "rows": {name: t.num_rows for name, t in tables.items()},
    }


def atspm_half(events: Path, config: Path, venv: Path) -> dict | None:
    python = venv / "bin" / "python"
    if not python.is_file():
        return None
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    result = subprocess.run(
        [str(python), str(REFERENCE), "--inner", "--timing", "--events", str(events),
         "--config", str(config)],
        capture_output=True, text=True, env=env, check=True,
    )  # fmt: skip
    return json.loads(result.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--smoke", action="store_true", help="2 devices x 1 day")
    parser.add_argument("--devices", type=int, default=27)
    parser.add_argument("--days", type=int, default=10)
    parser.add_argument("--venv", type=Path, default=DEFAULT_VENV)
    parser.add_argument("--acclab-half", nargs=3, metavar=("EVENTS", "CONFIG", "DATA"),
                        help=argparse.SUPPRESS)  # fmt: skip
    args = parser.parse_args()
    if args.acclab_half:
        events, config, data = map(Path, args.acclab_half)
        print(json.dumps(acclab_half(events, config, data)))
        return
    devices, days = (2, 1) if args.smoke else (args.devices, args.days)
    with tempfile.TemporaryDirectory(prefix="acclab-atspm-") as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        events, config, n = tile(folder, devices, days)
        print(f"log: {n:,} events ({devices} devices x {days} days of the sample), "
              f"{events.stat().st_size / 1e6:.1f} MB Parquet, written in "
              f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        done = subprocess.run(
            [sys.executable, __file__, "--acclab-half", str(events), str(config),
             str(folder / "data")],
            capture_output=True, text=True, env=env, check=True,
        )  # fmt: skip
        ours = json.loads(done.stdout.strip().splitlines()[-1])
        theirs = atspm_half(events, config, args.venv)
    print(f"acclab: {ours['events']:,} events | import {ours['import_s']:.1f} s "
          f"(CPU {ours['import_cpu_s']:.1f} s) | "
          f"measures {sum(ours['measures_s'].values()):.1f} s "
          f"(CPU {ours['cpu_s'] - ours['import_cpu_s']:.1f} s) | total {ours['wall_s']:.1f} s "
          f"(CPU {ours['cpu_s']:.1f} s) | peak {ours['peak_mb']:.0f} MB")  # fmt: skip
    for name, seconds in ours["measures_s"].items():
        print(f"  {name:<22} {seconds:7.2f} s  {ours['rows'][name]:>9,} rows")
    print(
        f"acclab counts: actuations {ours['actuations']} | split-failure cycles "
        f"{ours['split_failure_cycles']} | split failures {ours['split_failures']}"
    )
    if theirs is None:
        print(
            f"atspm: skipped (no reference environment at {args.venv}; build it with "
            "python tests/fixtures/atspm/regenerate.py --venv DIR)"
        )
        return
    print(f"atspm {theirs['atspm']}: {theirs['events']:,} events | load + aggregate "
          f"{theirs['wall_s']:.1f} s (CPU {theirs['cpu_s']:.1f} s) | "
          f"peak {theirs['peak_mb']:.0f} MB")  # fmt: skip
    print(
        f"atspm counts: actuations {theirs['actuations']} | split-failure cycles "
        f"{theirs['split_failure_cycles']} | split failures {theirs['split_failures']}"
    )
    # the honest comparison: acclab's import + the measures atspm computes too (its six
    # tables; the platoon ratio is a column of arrivals_on_green) against atspm's load + its
    # tables (both start from the same Parquet file); every measure and the measures alone
    # beside it
    measures_s = sum(ours["measures_s"].values())
    measures_cpu_s = ours["cpu_s"] - ours["import_cpu_s"]
    shared_s = ours["import_s"] + sum(ours["measures_s"][m] for m in SHARED_WITH_ATSPM)
    print(
        f"acclab / atspm, wall time: import + the same measures {shared_s / theirs['wall_s']:.2f}"
        f" | import + all eight {ours['wall_s'] / theirs['wall_s']:.2f} (CPU time "
        f"{ours['cpu_s'] / theirs['cpu_s']:.2f}) | the eight measures alone "
        f"{measures_s / theirs['wall_s']:.2f} (CPU time {measures_cpu_s / theirs['cpu_s']:.2f})"
    )


if __name__ == "__main__":
    main()
