"""``acclab check``: the data tests of ``queries/tests`` over the store (or one study).

One summary table (each test, its rule, how many rows break it), then the first failing
rows of each failing test. The exit status is the caller's: :func:`check` returns the
number of failing tests (the CLI exits 1 when it is not 0); a bad data directory or an
unknown, incomplete or stale study is an AcclabError (exit 2) before any test runs.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
from rich.console import Console

from pipeline.commands.common import catalog
from pipeline.outputs.present import render
from pipeline.sql.checks import DataTestResult, run_data_tests
from pipeline.sql.loader import run_query

FAILING_ROWS_SHOWN = 10  # per failing test; `acclab sql` over the test's file shows them all


def data_tests(data_dir: Path, study: str | None = None) -> tuple[list[DataTestResult], int]:
    """Every data test's result on the store (or one study), and the number of runs read."""
    con = catalog(data_dir, study=study)
    n_runs = run_query(con, "run_count").column("n")[0].as_py()
    return run_data_tests(con, study_id=study), n_runs


def check(data_dir: Path, study: str | None, out: Console) -> int:
    """Print the data tests' summary and failing rows; return the number of failing tests."""
    results, n_runs = data_tests(data_dir, study)
    summary = pa.table(
        {
            "test": [r.name for r in results],
            "rule": [r.rule for r in results],
            "failing_rows": pa.array([r.failing.num_rows for r in results], pa.int64()),
            "result": ["pass" if r.passed else "FAIL" for r in results],
        }
    )
    scope = f"study {study}" if study else "the store"
    render(summary, "table", title=f"data tests over {scope}", console=out, limit=None)
    failed = [r for r in results if not r.passed]
    for result in failed:
        render(
            result.failing,
            "table",
            title=f"{result.name}: {result.rule}",
            console=out,
            limit=FAILING_ROWS_SHOWN,
            more_hint=f"the SQL is queries/tests/{result.name}.sql",
        )
    out.print(
        f"{len(results) - len(failed)} of {len(results)} data tests pass over {n_runs} run(s)",
        highlight=False,
        markup=False,
    )
    return len(failed)
