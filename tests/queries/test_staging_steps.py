"""queries/staging/steps.sql over Parquet files written before and after ``odometer_m``."""

from pathlib import Path

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq

from eventlog.schema import steps_schema
from pipeline.sql.loader import staging_sql

ROW = {"run_id": "r", "t": 1.0, "veh_id": 0, "vtype": "ordinary"}


def _read(path: Path) -> list[tuple]:
    sql = staging_sql("steps", f"read_parquet(['{path}'])")
    return duckdb.sql(f"select run_id, x, odometer_m from ({sql})").fetchall()


def test_a_batch_without_odometer_m_reads_it_as_null(tmp_path: Path) -> None:
    schema = steps_schema()
    old_schema = pa.schema([f for f in schema if f.name != "odometer_m"])  # older code
    old = tmp_path / "old.parquet"
    pq.write_table(pa.Table.from_pylist([{**ROW, "x": 8.5}], schema=old_schema), old)
    new = tmp_path / "new.parquet"
    pq.write_table(pa.Table.from_pylist([{**ROW, "odometer_m": 3.0}], schema=schema), new)
    assert _read(old) == [("r", 8.5, None)]
    assert _read(new) == [("r", None, 3.0)]
