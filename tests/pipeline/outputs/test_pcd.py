"""The Purdue Coordination Diagram of the atspm sample's phase 2: its arrivals are the raw
log's, counted here from the file with pyarrow; the PNG shows the bands; a phase without
cycles is one line."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from PIL import Image

from pipeline.errors import AcclabError
from pipeline.ingest.hires import import_hires
from pipeline.outputs import pcd
from pipeline.sql.catalog import open_catalog
from pipeline.sql.loader import run_metric

SAMPLE = Path(__file__).resolve().parents[2] / "fixtures" / "atspm" / "sample"


@pytest.fixture(scope="module")
def sample_con(tmp_path_factory):
    data = tmp_path_factory.mktemp("pcd")
    import_hires(data, SAMPLE / "events.parquet", SAMPLE / "config.parquet")
    return open_catalog(data, notice=None)


def test_arrivals_are_the_logs_advance_actuations_between_reds(sample_con):
    log = pq.read_table(SAMPLE / "events.parquet")
    config = pq.read_table(SAMPLE / "config.parquet").to_pylist()
    advance = [c["Parameter"] for c in config if c["Phase"] == 2 and c["Function"] == "Advance"]
    greens = log.filter(pc.and_(pc.equal(log["EventId"], 1), pc.equal(log["Parameter"], 2)))
    first_green = np.min(greens["TimeStamp"].to_numpy())
    reds = log.filter(pc.and_(pc.equal(log["EventId"], 10), pc.equal(log["Parameter"], 2)))
    red_times = np.sort(reds["TimeStamp"].to_numpy())
    red_times = red_times[red_times > first_green]  # a red before any green starts none
    on = log.filter(
        pc.and_(
            pc.equal(log["EventId"], 82),
            pc.is_in(log["Parameter"], value_set=pc.cast(advance, "int64")),
        )
    )
    t = on["TimeStamp"].to_numpy()
    yellows = log.filter(pc.and_(pc.equal(log["EventId"], 8), pc.equal(log["Parameter"], 2)))
    yellow_times = yellows["TimeStamp"].to_numpy()
    # a cycle runs from one begin red clearance to the next, when a begin yellow lies
    # between them (the log misses one 8 of phase 2: that cycle is left out)
    cycles = [(a, b) for a, b in itertools.pairwise(red_times)
              if ((yellow_times > a) & (yellow_times < b)).any()]  # fmt: skip
    expected = sum(int(((t >= a) & (t < b)).sum()) for a, b in cycles)
    summary = [r for r in run_metric(sample_con, "pcd").to_pylist() if r["phase"] == 2]
    assert summary[0]["arrivals"] == expected > 500
    assert summary[0]["n_cycles"] == len(cycles) == len(red_times) - 2


def test_the_png_has_the_bands(sample_con, tmp_path):
    path = pcd.draw(sample_con, tmp_path / "pcd.png", device="1136", phase=2)
    image = np.asarray(Image.open(path).convert("RGB")).reshape(-1, 3)
    assert Image.open(path).size == (1500, 500)
    colors = {tuple(c) for c in np.unique(image, axis=0)}
    for band in ((0xF4, 0xB6, 0xB6), (0xB9, 0xE4, 0xB9), (0xF7, 0xE5, 0x9A)):  # red, green, yellow
        assert band in colors


def test_a_phase_without_cycles_is_one_line(sample_con, tmp_path):
    with pytest.raises(AcclabError, match="no cycles of phase 3 of device '1136'"):
        pcd.draw(sample_con, tmp_path / "x.png", device="1136", phase=3)
    assert not (tmp_path / "x.png").exists()


def test_the_cli_imports_the_sample_then_queries_and_plots(tmp_path):
    """acclab import hires, acclab sql over split_failures (atspm's own count on this log:
    344 cycles, 5 split failures), acclab plot pcd."""
    from typer.testing import CliRunner

    import cli

    data = str(tmp_path / "data")
    runner = CliRunner()
    done = runner.invoke(cli.app, ["--data-dir", data, "import", "hires",
                                   str(SAMPLE / "events.parquet"), "--config",
                                   str(SAMPLE / "config.parquet")])  # fmt: skip
    assert done.exit_code == 0, done.output
    run_id = done.stdout.split("(run ")[1].split(")")[0]
    sql = runner.invoke(cli.app, ["--data-dir", data, "sql", "-f", "csv",
                                  "select count(*) as n, sum(cast(split_failure as int)) as f "
                                  "from split_failures"])  # fmt: skip
    assert sql.exit_code == 0 and sql.stdout.split() == ["n,f", "344,5"], sql.output
    plot = runner.invoke(cli.app, ["--data-dir", data, "plot", "pcd", "--run", run_id,
                                   "--device", "1136", "--phase", "6", "--out",
                                   str(tmp_path / "figs")])  # fmt: skip
    assert plot.exit_code == 0, plot.output
    assert Image.open(tmp_path / "figs" / "pcd-1136-phase6.png").size == (1500, 500)
