"""Turning result tables into what a person reads: rich tables, CSV, JSON."""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Literal

import pyarrow as pa
from rich.console import Console
from rich.table import Table

from pipeline.errors import AcclabError

Format = Literal["table", "csv", "json"]
FORMATS = ("table", "csv", "json")


def check_format(fmt: str) -> Format:
    if fmt not in FORMATS:
        raise AcclabError(f"unknown format {fmt!r} (choose table, csv or json)")
    return fmt  # type: ignore[return-value]


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return f"{value:.4g}" if abs(value) < 1e5 else f"{value:.6g}"
    return str(value)


def _jsonable(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (list, dict, str, int, float, bool)) or value is None:
        return value
    return str(value)


def render(table: pa.Table, fmt: str, *, title: str | None = None, console: Console) -> None:
    fmt = check_format(fmt)
    rows = table.to_pylist()
    if fmt == "json":
        records = [{k: _jsonable(v) for k, v in r.items()} for r in rows]
        console.file.write(json.dumps(records, indent=1, default=str) + "\n")
        return
    if fmt == "csv":
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(table.column_names)
        for r in rows:
            writer.writerow(["" if v is None else v for v in r.values()])
        console.file.write(buf.getvalue())
        return
    out = Table(title=title, show_lines=False, header_style="bold")
    for name in table.column_names:
        numeric = pa.types.is_integer(table.schema.field(name).type) or pa.types.is_floating(
            table.schema.field(name).type
        )
        out.add_column(name, justify="right" if numeric else "left")
    for r in rows:
        out.add_row(*(_cell(v) for v in r.values()))
    console.print(out)
    if not rows:
        console.print("(no rows)")


def render_tables(
    tables: dict[str, pa.Table],
    fmt: str,
    *,
    console: Console,
    titles: dict[str, str] | None = None,
) -> None:
    """Several named tables: one JSON document {name: rows}, CSV sections headed by
    ``# name`` lines, or one rich table after another."""
    fmt = check_format(fmt)
    if fmt == "json":
        body = {
            name: [{k: _jsonable(v) for k, v in row.items()} for row in table.to_pylist()]
            for name, table in tables.items()
        }
        console.file.write(json.dumps(body, indent=1, default=str) + "\n")
        return
    for name, table in tables.items():
        if fmt == "csv":
            console.file.write(f"# {name}\n")
        render(table, fmt, title=(titles or {}).get(name, name), console=console)
