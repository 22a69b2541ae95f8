"""The commands that read the store: ``analyze``, ``sql``, ``runs``, ``compare``,
``studies``, ``verify`` and ``prune``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow as pa
from rich.console import Console

from pipeline.commands.common import (
    _config_file,
    _where_to_point,
    catalog,
    progress_bar,
    readable_store,
)
from pipeline.errors import AcclabError
from pipeline.outputs import files as outputs
from pipeline.outputs.present import (
    MORE_HINT,
    check_format,
    render,
    render_tables,
    write_csv,
    write_json,
)
from pipeline.sql import sandbox
from pipeline.sql.catalog import stored_run_ids
from pipeline.sql.loader import metric_sql, run_metric, run_query
from pipeline.store.store import store_root


def analyze(
    data_dir: Path,
    metric: str,
    where: str | None,
    run_ids: list[str] | None,
    fmt: str,
    out: Console,
    variables: dict[str, object] | None = None,
    limit: int | None = 50,
    study: str | None = None,
) -> None:
    check_format(fmt)
    metric_sql(metric)  # unknown metric: fail before opening anything
    sandbox.check_variables(variables, metric)
    con = catalog(data_dir, where, run_ids=run_ids, study=study)
    table = run_metric(con, metric, variables=variables)
    render(table, fmt, title=metric, console=out, limit=limit)
    if fmt == "table":
        from pipeline.analysis.analytics import configuration_note

        note = configuration_note(con, table)
        if note:
            out.print(note, highlight=False, markup=False)


_OUT_SUFFIXES = (".parquet", ".csv", ".json")


def sql(
    data_dir: Path,
    query: str | None,
    file: Path | None,
    where: str | None,
    fmt: str,
    out: Console,
    out_file: Path | None = None,
    limit: int | None = 50,
    study: str | None = None,
    limits: sandbox.Limits | None = None,
) -> None:
    """``acclab sql``: one SELECT on the sandboxed connection (pipeline.sql.sandbox.Sandboxed,
    under its time and memory limits), printed (a table cut at ``limit`` rows; CSV and JSON
    streamed whole) or written to ``out_file`` (by suffix)."""
    check_format(fmt)
    limits = limits or sandbox.Limits()
    if (query is None) == (file is None):
        raise AcclabError("give either a query or --file, not both or neither")
    text = query if query is not None else _config_file(file, "SQL file").read_text()  # type: ignore[union-attr]
    sandbox.check_query(None, text)
    if out_file is not None:
        if out_file.suffix.lower() not in _OUT_SUFFIXES:
            raise AcclabError(f"--out {out_file}: name a .parquet, .csv or .json file")
        outputs.check_target(out_file, "--out")
    con = sandbox.Sandboxed(
        catalog(data_dir, where, study=study, memory_limit=limits.memory), limits
    )
    with con.stream(text) as reader:
        if out_file is None:
            render(
                reader, fmt, console=out, limit=limit,
                more_hint=f"{MORE_HINT}, --out FILE.parquet|.csv|.json to write them",
            )  # fmt: skip
            return
        rows = export(reader, out_file)
    out.print(f"wrote {rows} rows to {out_file}", highlight=False, markup=False)


def export(reader: pa.RecordBatchReader, out_file: Path) -> int:
    """Write every row of ``reader`` to ``out_file`` (.parquet, .csv or .json by suffix),
    atomically (pipeline.outputs.files); returns the number of rows."""
    import pyarrow.parquet as pq

    suffix = out_file.suffix.lower()
    with outputs.atomic_target(out_file, "--out") as tmp:
        if suffix == ".parquet":
            rows = 0
            with pq.ParquetWriter(tmp, reader.schema) as writer:
                for batch in reader:
                    writer.write_batch(batch)
                    rows += batch.num_rows
        else:
            with open(tmp, "w", encoding="utf-8", newline="") as f:
                rows = (write_csv if suffix == ".csv" else write_json)(reader, f)
    return rows


def list_runs(
    data_dir: Path,
    where: str | None,
    limit: int | None,
    fmt: str,
    out: Console,
    *,
    study: str | None = None,
    stale: bool = False,
) -> None:
    check_format(fmt)
    if limit is not None and limit < 1:
        raise AcclabError("--limit must be at least 1")
    if where is not None:
        sandbox.check_expression(where, "--where")
    if stale:
        stale_only = "batch_id in (select batch_id from batches where status = 'stale')"
        where = f"({where}) and {stale_only}" if where else stale_only
    from pipeline.store import index

    # the files of every batch checked (stat) first, so that no batch whose files are gone
    # or damaged since it was indexed is listed (the catalog itself checks only what it reads)
    index.scan(readable_store(data_dir), check_files=True)
    con = catalog(data_dir, where, study=study, include_stale=stale, notice=None, checked=True)
    table = run_query(
        con, "run_list"
    )  # whole values: a table display elides, csv and json never do
    total = len(stored_run_ids(con))
    title = f"runs ({total} in the store)"
    if where is not None:
        title = f"runs ({table.num_rows} selected of {total} in the store)"
    render(table, fmt, title=title, console=out, limit=limit)
    if total == 0 and fmt == "table":
        out.print(
            f"no runs in {store_root(readable_store(data_dir))} yet: run a simulation, or "
            f"{_where_to_point()}",
            highlight=False,
            markup=False,
        )


def analyze_topic(
    data_dir: Path,
    topic: str,
    where: str | None,
    run_ids: list[str] | None,
    fmt: str,
    out: Console,
    options: dict[str, Any] | None = None,
    limit: int | None = 50,
    study: str | None = None,
) -> None:
    """``acclab analyze discharge|fundamental|safety``: the topic's tables, one after another
    (over the runs --where, --run or --study select)."""
    from pipeline.analysis import analytics

    check_format(fmt)
    functions = {
        "discharge": analytics.discharge,
        "fundamental": analytics.fundamental,
        "safety": analytics.safety,
    }
    con = catalog(data_dir, where, run_ids=run_ids, study=study)
    result = functions[topic](con, **(options or {}))
    tables = result if isinstance(result, dict) else {topic: result}
    if len(tables) == 1:
        render(next(iter(tables.values())), fmt, title=topic, console=out, limit=limit)
        return
    render_tables(tables, fmt, console=out, limit=limit)


def compare(
    data_dir: Path,
    a: str | None,
    b: str | None,
    run_a: list[str] | None,
    run_b: list[str] | None,
    fmt: str,
    out: Console,
    limit: int | None = 50,
) -> None:
    """``acclab compare``: two run selections side by side, difference b - a, Welch 95 % CI."""
    from pipeline.analysis.compare import compare_runs

    check_format(fmt)
    selection_a = run_a or a
    selection_b = run_b or b
    if not selection_a or not selection_b:
        raise AcclabError("give selection A (--a or --run-a) and selection B (--b or --run-b)")
    if not run_a and a is not None:
        sandbox.check_expression(a, "--a")
    if not run_b and b is not None:
        sandbox.check_expression(b, "--b")
    con = catalog(data_dir)
    table = compare_runs(con, selection_a, selection_b)
    render(table, fmt, title="compare: b - a, Welch 95 % CI", console=out, limit=limit)


# ---------------------------------------------------------------- the store


def list_studies(data_dir: Path, fmt: str, out: Console) -> None:
    """Every study record with its size and whether it can be read now."""
    from pipeline.sql.catalog import study_status
    from pipeline.store import index, studies
    from pipeline.store.store import require_data_dir
    from pipeline.studies import command_for

    check_format(fmt)
    require_data_dir(data_dir)
    state = index.scan(data_dir)
    n_runs = {}
    for batch_id in state.runs.column("batch_id").to_pylist():
        n_runs[batch_id] = n_runs.get(batch_id, 0) + 1
    rows = []
    for record in studies.all_studies(data_dir):
        status = study_status(data_dir, record.study_id, state)
        rows.append(
            {
                "study": record.study_id,
                "batches": len(record.roles),
                "runs": sum(n_runs.get(b, 0) for b in record.batch_ids),
                "status": "ready" if status.ready
                else f"{len(status.stale)} stale, {len(status.missing)} missing",
                "created_at": record.created_at,
                "command": command_for(record),
            }
        )  # fmt: skip
    schema = pa.schema(
        [(n, pa.int64() if n in ("batches", "runs") else pa.string())
         for n in ("study", "batches", "runs", "status", "created_at", "command")]
    )  # fmt: skip
    render(pa.Table.from_pylist(rows, schema=schema), fmt, title="studies", console=out)


def verify(data_dir: Path, out: Console) -> None:
    """SHA-256 of every file of every batch; quarantine what fails (one stderr line each,
    pipeline.store.store.set_aside). Exit 2 if any failed."""
    from pipeline.store import store

    store.require_data_dir(data_dir)
    batches = store.complete_batches(data_dir)
    failed = []
    with progress_bar(Console(stderr=True)) as bar:
        task = bar.add_task("verify", total=len(batches), label="")
        for path in batches:
            problem = store.verify_batch(path, deep=True)
            if problem:
                failed.append((path.name, problem))
            bar.update(task, advance=1, label=path.name)
    for path in batches:
        problem = dict(failed).get(path.name)
        if problem:
            store.set_aside(data_dir, path, problem)
    out.print(f"{len(batches) - len(failed)} of {len(batches)} batches verified")
    if failed:
        raise AcclabError(
            f"{len(failed)} batch(es) failed verification and were set aside in "
            "store/.quarantine; re-running their studies recomputes them"
        )


def prune(data_dir: Path, stale: bool, out: Console) -> None:
    from pipeline.store import index, store

    if not stale:
        raise AcclabError("say what to remove: --stale (the batches computed by other code)")
    store.require_data_dir(data_dir)
    doomed = [b.batch_id for b in index.scan(data_dir).stale]
    removed = store.prune(data_dir, doomed)
    out.print(f"removed {removed} stale batch(es)")
