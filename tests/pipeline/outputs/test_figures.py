"""Every figure is written from a small store: a valid PNG of the expected size, not blank."""

from __future__ import annotations

from pathlib import Path

import duckdb
import numpy as np
import pyarrow as pa
import pytest
from PIL import Image

from pipeline.outputs import figures
from pipeline.sql.catalog import open_catalog

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SIZE_PX = (int(figures.FIG_SIZE_IN[0] * figures.DPI), int(figures.FIG_SIZE_IN[1] * figures.DPI))


@pytest.fixture(scope="module")
def built(study_store):
    return study_store


@pytest.fixture(scope="module")
def con(study_store) -> duckdb.DuckDBPyConnection:
    return open_catalog(study_store.data_dir, study=study_store.studies["penetration"])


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


def test_every_figure_with_data_is_written(built, tmp_path: Path):
    """``plot all`` draws each figure whose study exists and names the command for the rest."""
    result = figures.plot(built.data_dir, "all", tmp_path, studies=built.studies)
    assert {p.name for p in result.paths} == EXPECTED_FILES
    for p in result.paths:
        assert_png(p)
    assert {name for name, _ in result.skipped} == {"queues", "travel-times", "paired-differences"}
    assert all("acclab reproduce arterial" in why for _, why in result.skipped)


def test_one_figure_by_name(built, tmp_path: Path) -> None:
    (path,) = figures.plot(built.data_dir, "trajectories-red", tmp_path).paths
    assert path == tmp_path / "trajectories_red_light.png"
    assert_png(path)


def test_missing_study_names_its_command(tmp_path: Path) -> None:
    import pipeline.studies  # noqa: F401 - tells the store how each study is produced

    commands = {
        "table3": "acclab reproduce throughput",
        "penetration": "acclab reproduce penetration",
        "macro": "acclab reproduce macro",
        "arterial": "acclab reproduce arterial",
    }
    (tmp_path / "empty").mkdir()
    for name, spec in figures.FIGURES.items():
        with pytest.raises(figures.FigureDataError) as info:
            figures.plot(tmp_path / "empty", name, tmp_path)
        assert "\n" not in str(info.value)
        assert f"run `{commands[spec.study]}`" in str(info.value)
    with pytest.raises(figures.FigureDataError, match="unknown figure"):
        figures.plot(tmp_path / "empty", "nope", tmp_path)


def test_throughput_by_share_cells(con: duckdb.DuckDBPyConnection) -> None:
    rows = figures.throughput_by_share(con).to_pylist()
    cell = {(r["experiment"], r["model"], r["kind"], r["share"]): r for r in rows}
    # share 0 is drawn in both panels; IIDM gives the paper's Table 3 numbers (a_max 1.5)
    assert cell[("red_light", "iidm", "acc", 0.0)]["median_veh_per_min"] == 21.0
    assert cell[("red_light", "iidm", "cacc", 0.0)]["median_veh_per_min"] == 21.0
    assert cell[("free_road", "iidm", "acc", 0.0)]["median_veh_per_min"] == 23.0
    assert cell[("red_light", "iidm", "acc", 0.5)]["orderings"] == 3
    # 100 % CACC, red light: the paper's figure shows 36 veh/min for every model
    assert cell[("red_light", "iidm", "cacc", 1.0)]["median_veh_per_min"] == 36.0


def test_equilibrium_curve_matches_the_paper(con: duckdb.DuckDBPyConnection) -> None:
    eq = figures.equilibrium_curve(con).to_pylist()
    at = {(r["experiment"], r["kind"], r["share"]): r["veh_per_h"] for r in eq}
    assert at[("free_road", "acc", 0.0)] == pytest.approx(1440.0)
    assert at[("free_road", "acc", 1.0)] == pytest.approx(2400.0)
    assert at[("free_road", "cacc", 1.0)] == pytest.approx(3000.0)
    # red light: capped by k Delta / (g' + l) = 300 / 8 = 37.5 veh/min
    assert at[("red_light", "cacc", 1.0)] == pytest.approx(37.5 * 60)


def _queue_rows() -> pa.Table:
    t = np.arange(0.0, 3600.0, 90.0)
    n = len(t)
    return pa.table(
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


def test_queue_and_travel_time_figures_plot_their_rows(tmp_path: Path, monkeypatch) -> None:
    """The plotted numbers (not the PNG): each run's queue line is its rows, each bar the
    hand-made travel time of its (route, ACC/CACC, class, share)."""
    drawn = {}

    def save(fig, out_dir, name):
        drawn[name] = fig
        return Path(out_dir) / f"{name}.png"

    monkeypatch.setattr(figures, "_save", save)
    figures.draw_queue_dynamics(_queue_rows(), tmp_path)
    ax_max, ax_min = drawn["queues"].axes
    t = np.arange(0.0, 3600.0, 90.0)
    lines = ax_max.get_lines()
    assert len(lines) == 2
    np.testing.assert_array_equal(lines[0].get_xdata(), t)
    np.testing.assert_array_equal(lines[0].get_ydata(), np.minimum(t / 60, 36))
    np.testing.assert_array_equal(lines[1].get_ydata(), np.minimum(t / 120, 36))
    np.testing.assert_array_equal(ax_min.get_lines()[0].get_ydata(), np.minimum(t / 200, 10))
    shares = (0, 25, 50, 75)
    rows = [
        {"scenario": "nb", "model": "idm", "share_pct": float(s), "class": c,
         "a_acc_s": 1000.0 * k + s, "a_cacc_s": 1000.0 * k + 500 + s,
         "b_acc_s": 100.0 * k + s, "b_cacc_s": 100.0 * k + 50 + s}
        for s in shares for k, c in enumerate(("ordinary", "equipped", "all"))
    ]  # fmt: skip
    figures.draw_travel_times(pa.Table.from_pylist(rows), tmp_path)
    for ax, (scale, cacc) in zip(drawn["travel_times"].axes, ((1000, 500), (100, 50)), strict=True):
        heights = [p.get_height() for p in ax.patches]
        # bars in order (ACC, CACC) x (ordinary, equipped, all), each over the four shares
        expected = [
            scale * k + (cacc if kind == "cacc" else 0) + s
            for kind in ("acc", "cacc")
            for k in range(3)
            for s in shares
        ]
        assert heights == expected


def test_queue_and_travel_time_drawings(tmp_path: Path) -> None:
    assert_png(figures.draw_queue_dynamics(_queue_rows(), tmp_path))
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
