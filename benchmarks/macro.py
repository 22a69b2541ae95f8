"""Benchmark of the macro sweep: link-updates per second.

The sweep is the paper's section 3 grid: 3 models x 3 a_max (0.8, 1.5, 2.5) x 2
experiments (free road, red light) x 2 variants (default, paper-literal), 240 links,
1200 steps each. Prints, per stage, the wall time and link-updates per second
(links x steps / wall): the compiled loop alone (``integrate``), the whole
``simulate`` (loop plus the Arrow tables, links logged every ``record_every`` steps),
and the same step vectorized with plain numpy (``reference.run``, one pass) as the
baseline that justifies the numba loop.

Run: ``python benchmarks/macro.py [--repeat N] [--record-every K]``. The first
(compiling) call is timed separately and left out of the rates.
"""

from __future__ import annotations

import argparse
import itertools
import time

from pipeline.analysis import paper
from simulators.macro import MacroConfig, integrate, reference, simulate


def sweep(record_every: int) -> list[MacroConfig]:
    configs = []
    for model, a_max, experiment, literal in itertools.product(
        paper.MODELS, paper.A_MAX_VALUES, paper.EXPERIMENTS, (False, True)
    ):
        kwargs = {
            "model": model,
            "a_max_mps2": a_max,
            "experiment": experiment,
            "record_every": record_every,
        }
        configs.append(MacroConfig.paper_literal(**kwargs) if literal else MacroConfig(**kwargs))
    return configs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="passes over the sweep")
    parser.add_argument("--record-every", type=int, default=10, help="links log period")
    parser.add_argument("--smoke", action="store_true", help="2 runs, 1 pass (seconds)")
    args = parser.parse_args()
    configs = sweep(args.record_every)
    if args.smoke:
        configs, args.repeat = configs[:2], 1
    updates = sum(c.n_links * c.n_steps for c in configs) * args.repeat

    start = time.perf_counter()
    integrate(configs[0])
    first = time.perf_counter() - start

    rows = []
    for name, fn in (("integrate (loop)", integrate), ("simulate (loop+tables)", simulate)):
        start = time.perf_counter()
        for _ in range(args.repeat):
            for config in configs:
                fn(config)
        wall = time.perf_counter() - start
        rows.append((name, wall, updates / wall, args.repeat))
    start = time.perf_counter()
    refs = [reference.run(config) for config in configs]
    wall = time.perf_counter() - start
    rows.append(("numpy reference", wall, updates / args.repeat / wall, 1))
    # checks of the timed work (the test of --smoke reads them): the loop and the numpy
    # transcription agree, and no vehicle is created or lost (stored now - stored at the
    # start = inflow - outflow)
    diff = balance = 0.0
    for config, (rho_ref, _, det_ref) in zip(configs, refs, strict=True):
        tr = integrate(config)
        diff = max(
            diff, float(abs(tr.rho_final - rho_ref).max()), float(abs(tr.det_f - det_ref).max())
        )
        stored_change = (tr.rho_final.sum() - tr.rho_initial.sum()) * config.dx_m
        balance = max(balance, abs(stored_change - (tr.inflow_veh - tr.outflow_veh)))

    print(f"macro sweep: {len(configs)} runs, 240 links x 1200 steps each")
    print(f"first call (numba compile or cache load): {first:.2f} s")
    print(f"{'stage':<24}{'passes':>7}{'wall s':>10}{'runs/s':>10}{'link-updates/s':>18}")
    for name, wall, rate, passes in rows:
        runs_per_s = len(configs) * passes / wall
        print(f"{name:<24}{passes:>7}{wall:>10.3f}{runs_per_s:>10.1f}{rate:>18.3e}")
    print(f"max |loop - numpy| of final density and detector flux: {diff:.1e}")
    print(f"max vehicle balance error: {balance:.1e} veh")


if __name__ == "__main__":
    main()
