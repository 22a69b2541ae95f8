"""The data tests of ``queries/tests`` run over a catalog (``acclab check``).

Each file of ``queries/tests`` is a data test in the dbt sense (a singular test): one SELECT
returning the rows that break one rule (a duplicate key, a value outside its accepted set, a
row whose run or batch is missing), so an empty answer is a pass. :func:`run_data_tests`
runs every one of them, in name order, on one connection (a catalog over a whole store or
one study, or a connection over in-memory tables) and returns each test's failing rows as
the SQL gave them.

With a study (``study_id``), ``study_batches_exist`` reports that study's record only: the
``study_batches`` table lists the records of every study, and another study's missing batch
says nothing about this one. Every other test reads the catalog's views, which a study
already restricts to its batches.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from pipeline.sql.loader import load_queries, run_sql


@dataclass(frozen=True)
class DataTestResult:
    """One data test: its name (the file's), the rule (the header's summary), failing rows."""

    name: str
    rule: str
    failing: pa.Table

    @property
    def passed(self) -> bool:
        return self.failing.num_rows == 0


def data_test_names() -> list[str]:
    """The data tests of ``queries/tests``, in the order they run."""
    return sorted(load_queries().tests)


def run_data_tests(con: Any, *, study_id: str | None = None) -> list[DataTestResult]:
    """Every data test of ``queries/tests`` on ``con`` (see the module docstring)."""
    results = []
    for name, sql in sorted(load_queries().tests.items()):
        failing = run_sql(con, sql.text)
        if study_id is not None and "study_id" in failing.column_names:
            failing = failing.filter(pc.equal(failing["study_id"], study_id))
        results.append(DataTestResult(name, sql.header.get("summary", ""), failing))
    return results
