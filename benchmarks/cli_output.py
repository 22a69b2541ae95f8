"""CLI output benchmark: prints figures, asserts nothing (the rows of each written
file, read back, are printed for the test of --smoke).

    python benchmarks/cli_output.py [--rows 200000]

Times, in this process (no CLI start-up, about 1.4 s on the 2-core machine), the printing
of a steps-like table of ROWS rows and 14 columns read from DuckDB as a record batch
reader: as CSV and as JSON into /dev/null, as a rich table (cut at 50 rows), and
`sql --out` as Parquet, CSV and JSON. Target: 200 k rows as CSV in at most 5 s.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import duckdb
import pyarrow.parquet as pq
from rich.console import Console

from pipeline.commands import export
from pipeline.outputs.present import render, write_csv, write_json

QUERY = """
select 'micro-0123456789ab-r' || lpad((i % 100)::varchar, 3, '0') as run_id,
       ((i // 100) * 0.05)::double as t, (i % 60)::int as veh_id, 'ordinary' as vtype,
       'main' as edge, 'main' as lane, (i * 0.001)::double as x,
       (10.0 + (i % 7) * 0.25)::double as v, ((i % 5) * 0.1 - 0.2)::double as a,
       (30.5 - (i % 11))::double as gap, (i % 60 - 1)::int as leader_id,
       'follow' as cf_mode, null::int as platoon_id, null::varchar as platoon_role
from range({rows}) as r(i)
"""


def _rows_in(path: Path) -> int:
    """Data rows of a written file, read back without acclab (the --smoke test compares
    them with the rows asked for): Parquet footer, CSV lines less the header, JSON list."""
    if path.suffix == ".parquet":
        return pq.read_metadata(path).num_rows
    if path.suffix == ".csv":
        return len(path.read_text().splitlines()) - 1
    return len(json.loads(path.read_text()))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rows", type=int, default=200_000)
    parser.add_argument("--smoke", action="store_true", help="2 000 rows (seconds)")
    args = parser.parse_args()
    rows = 2_000 if args.smoke else args.rows
    con = duckdb.connect()
    query = QUERY.format(rows=rows)
    print(f"## printing {rows} rows x 14 columns")
    with open(os.devnull, "w") as sink:
        for name, write in (("csv", write_csv), ("json", write_json)):
            started = time.perf_counter()
            write(con.sql(query).to_arrow_reader(65536), sink)
            print(f"{name:>6}: {time.perf_counter() - started:6.2f} s")
        started = time.perf_counter()
        render(con.sql(query).to_arrow_reader(65536), "table", console=Console(file=sink))
        print(f" table: {time.perf_counter() - started:6.2f} s (50 rows shown)")
    with tempfile.TemporaryDirectory() as folder:
        for suffix in ("parquet", "csv", "json"):
            started = time.perf_counter()
            path = Path(folder) / f"out.{suffix}"
            export(con.sql(query).to_arrow_reader(65536), path)
            took_s = time.perf_counter() - started
            print(f"--out .{suffix}: {took_s:6.2f} s ({_rows_in(path)} rows read back)")


if __name__ == "__main__":
    main()
