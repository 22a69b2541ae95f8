"""The Purdue Coordination Diagram (``acclab plot pcd``), from the views only.

For one phase of one device: every vehicle's arrival at the stop bar as a dot at (time of
day, seconds since its cycle began), over the bands of each cycle: red from the cycle's
begin red clearance to the begin green, green to the begin yellow, yellow (and red
clearance) to the next begin red clearance. The numbers come from ``queries/final``:
``pcd_cycles`` (the bands), ``pcd_arrivals`` (the dots) and ``pcd`` (the % of arrivals on
green of the title); this module selects the device and phase and draws, nothing else.
A selection with several runs (a study) draws one panel per run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from pipeline.errors import AcclabError
from pipeline.outputs.files import atomic_target
from pipeline.sql.loader import run_metric

FIG_WIDTH_IN = 15.0
PANEL_HEIGHT_IN = 5.0
DPI = 100
MAX_PANELS = 12


def _select(table: pa.Table, device: str, phase: int) -> pa.Table:
    mask = pc.and_(pc.equal(table["device"], device), pc.equal(table["phase"], phase))
    return table.filter(mask)


def _times(column: pa.ChunkedArray) -> np.ndarray:
    return column.cast(pa.timestamp("us")).to_numpy().astype("datetime64[us]")


def draw(con, out_file: Path | str, *, device: str, phase: int) -> Path:
    """Write the PNG of ``device``'s ``phase`` over every run of ``con``'s selection."""
    summary = _select(run_metric(con, "pcd"), device, phase)
    if summary.num_rows == 0:
        raise AcclabError(
            f"no cycles of phase {phase} of device {device!r} in the selected runs (see "
            '`acclab sql "select distinct run_id, device, phase from pcd"`)'
        )
    if summary.num_rows > MAX_PANELS:
        raise AcclabError(
            f"{summary.num_rows} runs have phase {phase} of device {device!r}: select at most "
            f"{MAX_PANELS} (--run ID)"
        )
    cycles = _select(run_metric(con, "pcd_cycles"), device, phase)
    arrivals = _select(run_metric(con, "pcd_arrivals"), device, phase)
    # matplotlib is imported when a figure is drawn, not with the CLI (a second of start-up)
    from matplotlib.dates import DateFormatter
    from matplotlib.figure import Figure

    n = summary.num_rows
    fig = Figure(figsize=(FIG_WIDTH_IN, PANEL_HEIGHT_IN * n), dpi=DPI)
    axes = fig.subplots(n, 1, squeeze=False)[:, 0]
    for ax, row in zip(axes, summary.to_pylist(), strict=True):
        run_id = row["run_id"]
        cyc = cycles.filter(pc.equal(cycles["run_id"], run_id))
        arr = arrivals.filter(pc.equal(arrivals["run_id"], run_id))
        starts = _times(cyc["cycle_start"])
        lengths = cyc["cycle_length_s"].to_numpy()
        ends = starts + (lengths * 1e6).astype("timedelta64[us]")
        green = cyc["green_offset_s"].to_numpy()
        yellow = cyc["yellow_offset_s"].to_numpy()
        for i in range(len(starts)):
            x = [starts[i], ends[i]]
            ax.fill_between(x, 0, green[i], color="#f4b6b6", linewidth=0)
            ax.fill_between(x, green[i], yellow[i], color="#b9e4b9", linewidth=0)
            ax.fill_between(x, yellow[i], lengths[i], color="#f7e59a", linewidth=0)
        ax.step(starts, green, where="post", color="tab:green", linewidth=1.0, label="begin green")
        ax.step(starts, yellow, where="post", color="goldenrod", linewidth=1.0,
                label="begin yellow")  # fmt: skip
        ax.plot(_times(arr["timestamp"]), arr["time_in_cycle_s"].to_numpy(), ".", color="black",
                markersize=2.5, label="arrival")  # fmt: skip
        share = row["percent_aog"]
        aog = "no arrivals" if share is None else f"{100 * share:.1f} % arrivals on green"
        ax.set_title(
            f"Purdue Coordination Diagram, device {device} phase {phase}: {aog} "
            f"({row['arrivals']} arrivals, {row['n_cycles']} cycles; run {run_id})"
        )
        ax.set_ylabel("time in cycle (s, from the begin red)")
        ax.set_ylim(0, float(np.nanmax(lengths)) if len(lengths) else 1.0)
        ax.xaxis.set_major_formatter(DateFormatter("%H:%M"))
        ax.legend(loc="upper left", fontsize="small", framealpha=0.9)
    axes[-1].set_xlabel("time of day")
    fig.tight_layout()
    with atomic_target(Path(out_file), "figure") as tmp:
        fig.savefig(tmp, format="png")
    return Path(out_file)
