"""Two selections of runs side by side: every per-run metric, the difference, a Welch 95 % CI.

``compare_runs(con, selection_a, selection_b)`` runs the per-run metric queries
(``saturation``, ``throughput``, ``safety`` and ``run_travel_times``; a source without rows
for the selected runs, e.g. safety without a steps log or travel times of micro runs, is
left out) over the catalog, keeps the rows of the selected runs, stacks them into one long
table ``run_metrics(side, run_id, source, metric, key, value)`` (reshaping only) and runs
``queries/analyses/compare.sql`` on it, which computes n, mean and sd a side and the
difference ``b - a``; where both sides have at least two runs (replicates), Welch's 95 %
confidence interval is added from the statistics module (:func:`pipeline.analysis.stats.
welch_interval`, SciPy's t quantile). Each run is one sample: cycles and vehicles are
averaged inside the metric queries first.

A selection is an SQL predicate on the columns of ``runs`` (``"model = 'iidm' and share =
0.5"``) or a list of run ids (a single id must be a one-element list: a string is always a
predicate). A selection that matches no run, or an id not in the catalog, is an error.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import duckdb
import pyarrow as pa
import pyarrow.compute as pc

from pipeline.analysis import stats
from pipeline.errors import AcclabError
from pipeline.sql.loader import (
    VariableValue,
    load_queries,
    metric_sql,
    read_table,
    run_sql,
    runs_matching,
)

Selection = str | Sequence[str]

_RUN_METRICS_VIEW = "run_metrics"


@dataclass(frozen=True)
class MetricSource:
    """A per-run metric query and the columns compared.

    ``keys`` name a row inside one run (a detector, a vehicle type, a route); ``values`` are
    the compared columns. ``optional`` sources are skipped when their file is missing.
    """

    name: str
    keys: tuple[str, ...]
    values: tuple[str, ...]
    optional: bool = False


COMPARED: tuple[MetricSource, ...] = (
    MetricSource(
        "saturation",
        ("detector",),
        (
            "saturation_headway_s",
            "saturation_flow_veh_per_h",
            "start_up_lost_time_s",
            "n_vehicles",
        ),
    ),
    MetricSource("throughput", ("detector",), ("vehicles", "veh_per_min"), optional=True),
    MetricSource(
        "safety",
        ("vtype",),
        (
            "min_time_gap_s",
            "min_ttc_s",
            "share_ttc_below",
            "share_time_gap_below",
            "max_decel_m_per_s2",
            "max_abs_jerk_m_per_s3",
        ),
    ),
    # travel times (SUMO): skipped when the runs have no depart/arrive events
    MetricSource(
        "run_travel_times",
        ("route", "vtype"),
        ("mean_travel_time_s", "mean_insertion_delay_s", "n_arrived"),
    ),
)


def resolve_selection(con: duckdb.DuckDBPyConnection, selection: Selection) -> list[str]:
    """The run ids of a selection (a predicate on ``runs`` or a list of ids), sorted."""
    if isinstance(selection, str):
        if not selection.strip():
            raise AcclabError("an empty run selection")
        run_ids = runs_matching(con, selection)
        if not run_ids:
            raise AcclabError(f"the selection {selection!r} matches no run")
        return run_ids
    wanted = [str(r) for r in selection]
    if not wanted:
        raise AcclabError("an empty list of run ids")
    found = set(read_table(con, "runs", run_ids=wanted).column("run_id").to_pylist())
    missing = [r for r in wanted if r not in found]
    if missing:
        raise AcclabError(f"no run {missing[0]!r} in the catalog (see `acclab runs`)")
    return sorted(set(wanted))


def _selected_rows(
    con: duckdb.DuckDBPyConnection,
    source: MetricSource,
    run_ids: list[str],
    variables: Mapping[str, VariableValue] | None,
) -> pa.Table | None:
    if source.name not in load_queries().views:
        if source.optional:
            return None
        raise AcclabError(f"no view {source.name!r} in queries/")
    # the view itself (created with what it reads by run_sql), never its SQL pasted in here
    try:
        return read_table(con, source.name, variables=variables, run_ids=run_ids)
    except AcclabError:
        if source.optional:
            return None
        raise


def _long_form(table: pa.Table, source: MetricSource) -> pa.Table | None:
    """One row per (run, key, metric) of a per-run metric table (reshaping only)."""
    columns = set(table.column_names)
    if "run_id" not in columns or table.num_rows == 0:
        return None
    keys = [k for k in source.keys if k in columns]
    values = [v for v in source.values if v in columns]
    if not values:
        return None
    key: pa.Array | pa.ChunkedArray
    if keys:
        parts = [
            pc.binary_join_element_wise(
                f"{k}=", pc.fill_null(pc.cast(table[k], pa.string()), "null"), ""
            )
            for k in keys
        ]
        key = parts[0] if len(parts) == 1 else pc.binary_join_element_wise(*parts, ", ")
    else:
        key = pa.chunked_array([pa.array([""] * table.num_rows, pa.string())])
    n = table.num_rows
    pieces = [
        pa.table(
            {
                "run_id": pc.cast(table["run_id"], pa.string()),
                "source": pa.array([source.name] * n, pa.string()),
                "metric": pa.array([value] * n, pa.string()),
                "key": key,
                "value": pc.cast(table[value], pa.float64()),
            }
        )
        for value in values
    ]
    return pa.concat_tables(pieces)


def run_metrics_table(
    con: duckdb.DuckDBPyConnection,
    run_ids_a: Sequence[str],
    run_ids_b: Sequence[str],
    *,
    variables: Mapping[str, VariableValue] | None = None,
) -> pa.Table:
    """The long table compare.sql reads: side ('a'/'b'), run_id, source, metric, key, value.

    A run in both selections appears on both sides. Sources whose file is missing, or that
    have no rows for the selected runs (e.g. safety without a steps log), are left out.
    """
    selected = sorted(set(run_ids_a) | set(run_ids_b))
    sides = pa.table(
        {
            "run_id": pa.array([*run_ids_a, *run_ids_b], pa.string()),
            "side": pa.array(["a"] * len(run_ids_a) + ["b"] * len(run_ids_b), pa.string()),
        }
    )
    long_tables = []
    for source in COMPARED:
        rows = _selected_rows(con, source, selected, variables)
        if rows is None:
            continue
        long = _long_form(rows, source)
        if long is not None:
            long_tables.append(long)
    schema = pa.schema(
        [
            ("side", pa.string()),
            ("run_id", pa.string()),
            ("source", pa.string()),
            ("metric", pa.string()),
            ("key", pa.string()),
            ("value", pa.float64()),
        ]
    )
    if not long_tables:
        return schema.empty_table()
    stacked = pa.concat_tables(long_tables).join(sides, "run_id", join_type="inner")
    return stacked.select(schema.names).cast(schema)


def compare_runs(
    con: duckdb.DuckDBPyConnection,
    selection_a: Selection,
    selection_b: Selection,
    *,
    variables: Mapping[str, VariableValue] | None = None,
) -> pa.Table:
    """Side-by-side table of every per-run metric of two run selections (``acclab compare``).

    Columns (from ``compare.sql``): source, metric, key, n_a, mean_a, sd_a, n_b, mean_b,
    sd_b, diff (mean_b - mean_a), rel_diff, se_diff, welch_df, t_crit, ci95_low, ci95_high,
    significant. ``variables`` are the metric tunables (e.g. ``ttc_threshold_s``).
    """
    run_ids_a = resolve_selection(con, selection_a)
    run_ids_b = resolve_selection(con, selection_b)
    long = run_metrics_table(con, run_ids_a, run_ids_b, variables=variables)
    sql = metric_sql("compare")
    con.register(_RUN_METRICS_VIEW, long)
    try:
        summary = run_sql(con, sql)
    finally:
        con.unregister(_RUN_METRICS_VIEW)
    return with_welch(summary)


WELCH_COLUMNS = pa.schema(
    [
        ("se_diff", pa.float64()),
        ("welch_df", pa.float64()),
        ("t_crit", pa.float64()),
        ("ci95_low", pa.float64()),
        ("ci95_high", pa.float64()),
        ("significant", pa.bool_()),
    ]
)


def with_welch(summary: pa.Table) -> pa.Table:
    """``compare.sql``'s rows with Welch's 95 % interval of ``diff`` appended (se_diff,
    welch_df, t_crit, ci95_low, ci95_high, significant: the interval excludes 0); null
    where a side has fewer than two runs; with zero spread on both sides the interval is
    the difference itself (welch_df and t_crit null)."""
    columns: dict[str, list] = {f.name: [] for f in WELCH_COLUMNS}
    for r in summary.to_pylist():
        w = stats.welch_interval(r["n_a"], r["mean_a"], r["sd_a"], r["n_b"], r["mean_b"], r["sd_b"])
        values = (
            (None,) * 6 if w is None
            else (w.se, w.df, w.t_crit, w.low, w.high, w.low > 0 or w.high < 0)
        )  # fmt: skip
        for name, value in zip(columns, values, strict=True):
            columns[name].append(value)
    for f in WELCH_COLUMNS:
        summary = summary.append_column(f, pa.array(columns[f.name], f.type))
    return summary
