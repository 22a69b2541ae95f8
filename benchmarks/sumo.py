"""SUMO benchmark: simulated vehicle-steps per second of wall time, 1 simulated hour.

Runs the generated arterial (1 h of demand, run until empty) at 50 % CACC with the same
vehicles in every mode:

- ``bare``: no steps log, no queue events, no platoon manager (platoon_links "none"), no
  controller view and no edge exits (``controller_view`` and ``edge_exits`` off): SUMO with
  the stop-bar crossing loops and the signal polling only;
- ``controller``: bare plus the controller view (presence and advance detectors, phase
  events) and the edge exits, SUMO's own outputs parsed after the run;
- ``manager``: no steps log, no queue events, the platoon manager on the base links (every
  10 steps);
- ``study``: what a study run records by default with every metric table: the platoon
  manager on the base links, the queue events every 1 s (approach-lane halting numbers,
  the input of queue_lengths.sql), the controller view and the edge exits, no per-vehicle
  steps;
- ``steps_getters``: steps log every 1 s read with libsumo getters at the record steps (the
  default reader), no manager;
- ``steps_subscriptions``: the same steps log through libsumo vehicle subscriptions (SUMO
  computes them at every step), no manager;
- ``fcd_parquet``: SUMO's native FCD output as Parquet every 1 s (read back with pyarrow),
  no manager. ``steps_subscriptions`` and ``fcd_parquet`` are measured only when asked
  (``--modes``). SUMO 1.28 aborts the process when the FCD Parquet output includes the
  leader (``--fcd-output.max-leader-distance``: "Cannot append scalar of type float to
  builder for type int32"), so this mode writes no leader/gap and no platoon columns.

Vehicle-steps = sum over vehicles of (arrive - depart) / step length, from the events. The
machine is shared, so each mode runs ``--repeat`` times, interleaved, and the run with the
least CPU time of this process (``time.process_time``: libsumo runs in-process, and CPU time
is far less disturbed by other users' load than wall time) counts; wall time is printed
too. The overhead is per vehicle-step (platooning changes the number of vehicle-steps).

``--table DIR`` instead runs the Table 6/7 sweep (0/25/50/75 % ACC and CACC, base and
extra links, ``--seeds`` seeds, no steps log), writes each run's Parquet to DIR (reusing
runs already there) and prints the travel_times and platoon_links tables.

Usage: ``python benchmarks/sumo.py [--duration-s 3600] [--modes bare,manager,...]
[--scenario DIR]`` (``--scenario`` runs an external scenario directory instead of the
generated arterial).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import duckdb
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from pipeline.analysis import paper
from simulators.sumo import SumoConfig, simulate
from simulators.sumo import loop as sumo_loop
from simulators.sumo.run import run_one

DEFAULT_MODES = ("bare", "controller", "manager", "study", "steps_getters")


def vehicle_steps(events: pa.Table, dt_s: float) -> float:
    """Sum over vehicles of time in the network / step length."""
    dep = events.filter(pc.equal(events["kind"], "depart")).select(["veh_id", "t"])
    arr = events.filter(pc.equal(events["kind"], "arrive")).select(["veh_id", "t"])
    joined = dep.join(arr, "veh_id", right_suffix="_arr")
    t_end = pc.max(events["t"]).as_py()
    arr_t = pc.fill_null(joined["t_arr"], t_end)
    return float(pc.sum(pc.subtract(arr_t, joined["t"])).as_py()) / dt_s


def run_mode(
    mode: str, duration_s: float, seed: int, share: float, scenario: str = "arterial"
) -> tuple[float, float, int]:
    """(wall s, CPU s, vehicle-steps, steps rows) of one mode."""
    base = SumoConfig(
        scenario=scenario,
        duration_s=duration_s,
        seed=seed,
        share=share,
        kind="cacc",
        platoon_links="base" if mode in ("manager", "study") else "none",
        record_every_s=1.0 if mode.startswith("steps_") else 0.0,
        queue_every_s=1.0 if mode == "study" else 0.0,
        controller_view=mode in ("controller", "study"),
        edge_exits=mode in ("controller", "study"),
    )
    sumo_loop.READER = "subscriptions" if mode == "steps_subscriptions" else "getters"
    t0, c0 = time.perf_counter(), time.process_time()
    if mode == "fcd_parquet":
        with tempfile.TemporaryDirectory(prefix="acclab-fcd-") as tmp:
            fcd = f"{tmp}/fcd.parquet"
            args = (
                "--fcd-output", fcd,
                "--device.fcd.period", "1",
                "--fcd-output.attributes", "id,type,lane,pos,speed,acceleration,distance",
            )  # fmt: skip
            events = run_one(base, 0, extra_args=args).events
            steps = pq.read_table(fcd)
            steps = steps.filter(pc.is_valid(steps["vehicle_id"]))
            n_rows = steps.num_rows
    else:
        result = simulate(base)
        events = result.events
        n_rows = result.steps.num_rows
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    sumo_loop.READER = "getters"
    return wall, cpu, vehicle_steps(events, base.step_length_s), n_rows


def sweep(out: Path, seeds: list[int]) -> None:
    """The Table 6/7 runs (no steps log), one Parquet triple per run in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    grid = [("acc", 0.0, "base")]
    grid += [(k, s, "base") for s in paper.ARTERIAL_SHARES for k in paper.EQUIPPED_KINDS]
    grid += [("cacc", s, "extra") for s in paper.ARTERIAL_SHARES]
    for seed in seeds:
        for kind, share, links in grid:
            tag = f"{kind}-{round(share * 100)}-{links}-s{seed}"
            if (out / f"{tag}.runs.parquet").exists():
                continue
            cfg = SumoConfig(
                kind=kind, share=share, platoon_links=links, seed=seed, record_every_s=0.0
            )
            t0 = time.perf_counter()
            r = simulate(cfg)
            for name, tbl in r.tables().items():
                pq.write_table(tbl, out / f"{tag}.{name}.parquet")
            print(f"{tag}: {time.perf_counter() - t0:.1f} s wall", flush=True)


def print_tables(out: Path) -> None:
    # the metric views read each other (travel_times reads vehicle_trips): connect_tables
    # gives the catalog's views over these files
    from pipeline.sql.catalog import connect_tables

    tables = {}
    for name in ("runs", "events"):
        files = sorted(str(f) for f in out.glob(f"*.{name}.parquet"))
        tables[name] = duckdb.sql(f"select * from read_parquet({files!r})").to_arrow_table()
    con = connect_tables(tables["runs"], events=tables["events"])
    for metric in ("travel_times", "platoon_links"):
        rel = con.execute(f"select * from {metric}")
        cols = [d[0] for d in rel.description]
        print(f"\n{metric}")
        print(" | ".join(cols))
        for row in rel.fetchall():
            print(" | ".join("" if v is None else str(v) for v in row))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=3600.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--share", type=float, default=0.5)
    ap.add_argument("--modes", default=",".join(DEFAULT_MODES))
    ap.add_argument("--scenario", default="arterial")
    ap.add_argument("--table", type=Path, default=None)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--smoke", action="store_true", help="120 s of demand, once (seconds)")
    args = ap.parse_args()
    if args.smoke:
        args.duration_s, args.repeat = 120.0, 1
    if args.table is not None:
        sweep(args.table, [int(s) for s in args.seeds.split(",")])
        print_tables(args.table)
        return
    modes = args.modes.split(",")
    best: dict[str, tuple[float, float, float, int]] = {}
    for _ in range(args.repeat):  # interleaved repeats; the least CPU time counts
        for mode in modes:
            res = run_mode(mode, args.duration_s, args.seed, args.share, args.scenario)
            if mode not in best or res[1] < best[mode][1]:
                best[mode] = res
    print(f"best of {args.repeat} (interleaved, least CPU time)")
    print(
        "mode | wall_s | cpu_s | vehicle_steps | vehicle_steps_per_cpu_s | steps_rows | "
        "per veh-step vs bare (CPU) | (wall)"
    )
    for mode in modes:
        wall, cpu, vs, rows = best[mode]
        rel_cpu = rel_wall = ""
        if "bare" in best:
            b_wall, b_cpu, b_vs, _ = best["bare"]
            rel_cpu = f"{100 * ((cpu / vs) / (b_cpu / b_vs) - 1):+.1f} %"
            rel_wall = f"{100 * ((wall / vs) / (b_wall / b_vs) - 1):+.1f} %"
        print(
            f"{mode} | {wall:.1f} | {cpu:.1f} | {vs:.0f} | {vs / cpu:.0f} | {rows} | "
            f"{rel_cpu} | {rel_wall}",
            flush=True,
        )


if __name__ == "__main__":
    main()
