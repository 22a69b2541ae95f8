"""Reproductions of the paper's tables: run what is missing, then read the metric SQL.

``reproduce_throughput`` is the paper's Table 3: Gipps, IIDM, Helly x free road, red light
x a_max 0.8, 1.5, 2.5, vehicles through the first signal in the first 60 s of green. The
runs simulate 65 s so that the first vehicle *not* counted is visible too: several cells
sit within half a second of the cut-off (NOTES.md).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pyarrow as pa

from pipeline.catalog import open_catalog
from pipeline.queries import metric_sql, run_sql
from pipeline.runner import build_config, run_batch

MODELS = ("gipps", "iidm", "helly")
EXPERIMENTS = ("free_road", "red_light")
A_MAX_VALUES = (0.8, 1.5, 2.5)

# paper Table 3 (vehicles per minute through the first signal)
PAPER_TABLE3: dict[tuple[float, str, str], int] = {}
for _a, _exp, _vals in [
    (0.8, "free_road", (23, 20, 20)),
    (0.8, "red_light", (20, 19, 20)),
    (1.5, "free_road", (26, 23, 22)),
    (1.5, "red_light", (22, 21, 21)),
    (2.5, "free_road", (27, 24, 23)),
    (2.5, "red_light", (22, 22, 22)),
]:
    for _m, _v in zip(MODELS, _vals, strict=True):
        PAPER_TABLE3[(_a, _exp, _m)] = _v

Progress = Callable[[str], None]


def table3_configs(duration_s: float = 65.0) -> list[dict]:
    return [
        {
            "model": model,
            "experiment": experiment,
            "a_max_mps2": a_max,
            "duration_s": duration_s,
            "record_every": 1,
        }
        for a_max in A_MAX_VALUES
        for experiment in EXPERIMENTS
        for model in MODELS
    ]


def reproduce_throughput(data_dir: Path, progress: Progress | None = None) -> pa.Table:
    """Run (or reuse) the 18 cases and return our Table 3 beside the paper's."""
    run_ids: list[str] = []
    for overrides in table3_configs():
        config = build_config("micro", overrides)
        info = run_batch(data_dir, "micro", config)
        run_ids.extend(info.run_ids)
        if progress:
            progress(
                f"{overrides['model']} {overrides['experiment']} a_max {overrides['a_max_mps2']}"
            )
    con = open_catalog(data_dir)
    con.register("_table3_runs", pa.table({"run_id": run_ids}))
    con.register(
        "_paper_table3",
        pa.table(
            {
                "a_max": [k[0] for k in PAPER_TABLE3],
                "experiment": [k[1] for k in PAPER_TABLE3],
                "model": [k[2] for k in PAPER_TABLE3],
                "paper": list(PAPER_TABLE3.values()),
            }
        ),
    )
    sql = f"""
        with throughput as ({metric_sql("throughput")})
        select r.a_max, r.experiment, r.model, t.vehicles as ours, p.paper,
               t.vehicles = p.paper as match, t.last_in_window_s, t.first_after_window_s,
               r.run_id
        from throughput t
        join runs r using (run_id)
        join _table3_runs using (run_id)
        join _paper_table3 p using (a_max, experiment, model)
        where t.detector = 'x0'
        order by r.a_max, r.experiment, list_position(['gipps', 'iidm', 'helly'], r.model)
    """
    return run_sql(con, sql)
