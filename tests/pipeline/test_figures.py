"""Every figure is written from a small store: a valid PNG of the expected size, not blank."""

from __future__ import annotations

from pathlib import Path

import duckdb
import numpy as np
import pyarrow as pa
import pytest
from PIL import Image

from pipeline import figures
from pipeline.catalog import open_catalog
from pipeline.queries import metric_sql, run_sql
from pipeline.reproduce import table3_configs
from pipeline.runner import build_config, run_batch

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SIZE_PX = (int(figures.FIG_SIZE_IN[0] * figures.DPI), int(figures.FIG_SIZE_IN[1] * figures.DPI))


def build_store(data_dir: Path) -> Path:
    """Table 3's 18 runs, IIDM 50 / 100 % ACC and CACC (both experiments), three macro runs."""
    for overrides in table3_configs():
        run_batch(data_dir, "micro", build_config("micro", overrides))
    for kind in ("acc", "cacc"):
        for share, reps in ((0.5, 3), (1.0, 1)):
            for exp in ("free_road", "red_light"):
                cfg = dict(
                    model="iidm",
                    experiment=exp,
                    kind=kind,
                    share=share,
                    replicates=reps,
                    seed=1,
                    record_every=10,
                )
                run_batch(data_dir, "micro", build_config("micro", cfg))
    for a_max in (0.8, 1.5, 2.5):
        cfg = dict(model="iidm", experiment="red_light", a_max_mps2=a_max, record_every=10)
        run_batch(data_dir, "macro", build_config("macro", cfg))
    return data_dir


@pytest.fixture(scope="module")
def con(tmp_path_factory: pytest.TempPathFactory) -> duckdb.DuckDBPyConnection:
    return open_catalog(build_store(tmp_path_factory.mktemp("store")))


def assert_png(path: Path) -> None:
    assert path.is_file()
    assert path.read_bytes()[:8] == PNG_MAGIC
    with Image.open(path) as img:
        assert img.size == SIZE_PX
        pixels = np.asarray(img.convert("L"), dtype=np.float64)
    assert pixels.std() > 10.0, "figure looks blank"
    assert (pixels < 128).mean() > 0.005, "figure has almost no ink"


EXPECTED_FILES = {
    "trajectories_free_road.png",
    "trajectories_red_light.png",
    "detector_free_road.png",
    "detector_red_light.png",
    "amax_comparison.png",
    "acc_portion_free_road.png",
    "acc_portion_red_light.png",
    "throughput_share.png",
    "macro_contours.png",
}


def test_every_figure_with_data_is_written(con: duckdb.DuckDBPyConnection, tmp_path: Path):
    """``plot all`` draws each figure whose runs exist (SUMO ones have none here)."""
    paths = figures.plot(con, "all", tmp_path)
    assert {p.name for p in paths} == EXPECTED_FILES
    for p in paths:
        assert_png(p)


def test_one_figure_by_name(con: duckdb.DuckDBPyConnection, tmp_path: Path) -> None:
    (path,) = figures.plot(con, "trajectories-red", tmp_path)
    assert path == tmp_path / "trajectories_red_light.png"
    assert_png(path)


def test_missing_runs_raise_one_line_error(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    empty = open_catalog(tmp_path / "empty")
    for name in figures.FIGURES:
        with pytest.raises(figures.FigureDataError) as info:
            figures.plot(empty, name, tmp_path)
        assert "\n" not in str(info.value)
    with pytest.raises(figures.FigureDataError, match="acclab reproduce throughput"):
        figures.trajectories(empty, tmp_path, "red_light")
    with pytest.raises(figures.FigureDataError, match="unknown figure"):
        figures.plot(empty, "nope", tmp_path)


def test_throughput_by_share_is_the_sql_median(con: duckdb.DuckDBPyConnection) -> None:
    rows = figures.throughput_by_share(con).to_pylist()
    cell = {(r["experiment"], r["model"], r["kind"], r["share"]): r for r in rows}
    # share 0 is the Table 3 run, drawn in both panels
    t = run_sql(
        con,
        f"with t as ({metric_sql('throughput')}) select t.veh_per_min from t "
        "join runs using (run_id) where simulator = 'micro' and experiment = 'red_light' "
        "and model = 'iidm' "
        "and a_max = 1.5 and share = 0 and detector = 'x0'",
    )
    assert cell[("red_light", "iidm", "acc", 0.0)]["median_veh_per_min"] == t[0][0].as_py()
    assert cell[("red_light", "iidm", "cacc", 0.0)]["median_veh_per_min"] == t[0][0].as_py()
    assert cell[("red_light", "iidm", "acc", 0.5)]["orderings"] == 3
    assert cell[("free_road", "iidm", "acc", 0.0)]["median_veh_per_min"] == 23.0  # paper: 23


def test_equilibrium_curve_matches_the_paper(con: duckdb.DuckDBPyConnection) -> None:
    eq = figures.equilibrium_curve(con).to_pylist()
    at = {(r["experiment"], r["kind"], r["share"]): r["veh_per_h"] for r in eq}
    assert at[("free_road", "acc", 0.0)] == pytest.approx(1440.0)
    assert at[("free_road", "acc", 1.0)] == pytest.approx(2400.0)
    assert at[("free_road", "cacc", 1.0)] == pytest.approx(3000.0)
    # red light: capped by k Delta / (g' + l) = 300 / 8 = 37.5 veh/min
    assert at[("red_light", "cacc", 1.0)] == pytest.approx(37.5 * 60)


def test_queue_and_travel_time_drawings(tmp_path: Path) -> None:
    t = np.arange(0.0, 3600.0, 90.0)
    n = len(t)
    queues = pa.table(
        {
            "run_id": ["a"] * n + ["b"] * n,
            "approach": ["e1"] * (2 * n),
            "cycle_start_s": np.r_[t, t],
            "max_halting_veh": np.r_[np.minimum(t / 60, 36), np.minimum(t / 120, 36)],
            "residual_veh": np.r_[np.minimum(t / 200, 10), np.zeros(n)],
            "kind": ["acc"] * (2 * n),
            "share": [0.0] * n + [0.5] * n,
        }
    )
    assert_png(figures.draw_queue_dynamics(queues, tmp_path))
    rows = [
        dict(
            scenario="nb",
            model="idm",
            share_pct=float(s),
            **{"class": c},
            a_acc_s=1900.0 - 3 * s,
            a_cacc_s=1850.0 - 2 * s,
            b_acc_s=760.0 - s,
            b_cacc_s=740.0 - s,
        )
        for s in (0, 25, 50, 75)
        for c in ("ordinary", "equipped", "all")
    ]
    assert_png(figures.draw_travel_times(pa.Table.from_pylist(rows), tmp_path))
