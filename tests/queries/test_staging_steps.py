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


def test_the_catalog_reads_old_and_new_batches_together_in_either_order(tmp_path: Path) -> None:
    # pipeline.sql.catalog.parquet_source is what the catalog's steps view reads: one file of a
    # batch written before odometer_m existed, one after, listed in both orders
    from pipeline.sql.catalog import parquet_source

    schema = steps_schema()
    old_schema = pa.schema([f for f in schema if f.name != "odometer_m"])
    old, new = tmp_path / "old.parquet", tmp_path / "new.parquet"
    pq.write_table(pa.Table.from_pylist([{**ROW, "run_id": "o", "x": 8.5}], old_schema), old)
    pq.write_table(pa.Table.from_pylist([{**ROW, "run_id": "n", "odometer_m": 3.0}], schema), new)
    expected = [("n", None, 3.0), ("o", 8.5, None)]
    for files in ([old, new], [new, old]):
        sql = staging_sql("steps", parquet_source("steps", [str(f) for f in files]))
        got = duckdb.sql(f"select run_id, x, odometer_m from ({sql}) order by run_id").fetchall()
        assert got == expected, files
