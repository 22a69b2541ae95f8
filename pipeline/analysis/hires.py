"""Controller-log analytics: the real intersection against the simulated models.

:func:`saturation_comparison` runs ``queries/final/saturation_comparison.sql`` (one row per
run: a field log's or SUMO run's discharge over its stop-bar presence detectors, a micro
run's over its stop-bar detector) with its tunables; ``acclab analyze metric
saturation_comparison`` prints the same table. Python computes nothing here.
"""

from __future__ import annotations

import duckdb
import pyarrow as pa

from pipeline.analysis.analytics import run_metric


def saturation_comparison(
    con: duckdb.DuckDBPyConnection,
    *,
    presence_max_headway_s: float = 4.0,
    crossing_max_headway_s: float = 10.0,
    saturation_from_position: int = 5,
    lost_time_positions: int = 4,
) -> pa.Table:
    """Saturation headway, saturation flow and start-up lost time of every run of ``con``:
    ``presence_max_headway_s`` ends a queue over a presence detector (field, SUMO),
    ``crossing_max_headway_s`` one over a micro run's detector (docs/atspm.md)."""
    return run_metric(
        con,
        "saturation_comparison",
        {
            "hires_discharge_max_headway_s": presence_max_headway_s,
            "discharge_max_headway_s": crossing_max_headway_s,
            "saturation_from_position": saturation_from_position,
            "lost_time_positions": lost_time_positions,
        },
    )
