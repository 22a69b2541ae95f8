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


@pytest.mark.slow
def test_every_figure_with_data_is_written(study_figures):
    """``plot all`` draws each figure whose study exists and names the command for the rest
    (the session's one ``plot all`` of the study store)."""
    result = study_figures
    assert {p.name for p in result.paths} == EXPECTED_FILES
    for p in result.paths:
        assert_png(p)
    assert {name for name, _ in result.skipped} == {
        "queues", "travel-times", "paired-differences", "signal-performance"
    }  # fmt: skip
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


@pytest.fixture
def drawn(monkeypatch) -> dict:
    """The Figure objects the figure functions save, by name (no PNG written)."""
    out: dict = {}

    def save(fig, out_dir, name):
        out[name] = fig
        return Path(out_dir) / f"{name}.png"

    monkeypatch.setattr(figures, "_save", save)
    return out


def _legend_labels(ax) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def test_throughput_share_names_both_bounds(con, drawn, tmp_path: Path) -> None:
    figures.throughput_share(con, tmp_path)
    axes = drawn["throughput_share"].axes
    titles = {ax.get_title(): ax for ax in axes}
    red_acc = titles["ACC — red light ahead"]
    labels = _legend_labels(red_acc)
    assert "equilibrium" not in labels  # the min of two bounds is never called equilibrium
    assert figures.EQUILIBRIUM_LABEL in labels and figures.CAPACITY_LABEL in labels
    # red light, 100 % CACC: the capacity line is k Delta / (g' + l) = 300 / 8 veh/min
    cacc = titles["CACC — red light ahead"]
    (cap_cacc,) = [ln for ln in cacc.get_lines() if ln.get_label() == figures.CAPACITY_LABEL]
    assert cap_cacc.get_ydata()[-1] == pytest.approx(37.5)
    # free road has no storage bound: only the equilibrium line
    assert figures.CAPACITY_LABEL not in _legend_labels(titles["ACC — free road ahead"])
    # every panel is labelled with its own kind's share
    assert {ax.get_xlabel() for t, ax in titles.items() if t.startswith("ACC")} == {"ACC share (%)"}
    assert {ax.get_xlabel() for t, ax in titles.items() if t.startswith("CACC")} == {
        "CACC share (%)"
    }


def test_acc_portion_reference_lines_have_entries_and_no_empty_panel(con, drawn, tmp_path):
    figures.acc_portion_points(con, tmp_path, "red_light")
    fig = drawn["acc_portion_red_light"]
    # the penetration study is stored without a steps log: no acceleration panel at all
    assert len(fig.axes) == 3
    assert all("acceleration" not in ax.get_ylabel() for ax in fig.axes)
    assert figures.NO_ACCEL_NOTE in [t.get_text() for t in fig.texts]
    labels = _legend_labels(fig.axes[0])
    # the three horizontal lines: the free-road equilibrium at 0 %, 100 % ACC, 100 % CACC
    assert [lab for lab in labels if "equilibrium" in lab] == [
        "free-road equilibrium, 0 %: 1440 veh/h",
        "free-road equilibrium, 100 % ACC: 2400 veh/h",
        "free-road equilibrium, 100 % CACC: 3000 veh/h",
    ]


def test_macro_contours_use_a_perceptually_uniform_colormap(built, drawn, tmp_path):
    con = open_catalog(built.data_dir, study=built.studies.get("macro", "macro"))
    figures.macro_contours(con, tmp_path)
    meshes = [c for ax in drawn["macro_contours"].axes for c in ax.collections]
    assert meshes and {m.get_cmap().name for m in meshes} == {"viridis"}


def _paired_row(route, comparison, share, mean, n, low=None, high=None):
    return {"route": route, "comparison": comparison, "share_pct": share, "mean_diff_s": mean,
            "t_low_s": low, "t_high_s": high, "boot_low_s": low, "boot_high_s": high,
            "n_seeds": n, "class": "all", "context_id": "c"}  # fmt: skip


def test_paired_differences_draw_no_interval_at_one_seed(drawn, tmp_path):
    rows = [
        _paired_row("all", "cacc_vs_acc", 25, -4.0, 1),  # one seed: no interval
        _paired_row("all", "cacc_vs_acc", 50, -6.0, 3, -9.0, -2.0),
        _paired_row("all", "acc_vs_0", 25, 1.0, 1),
    ]
    figures.draw_paired_differences(rows, tmp_path)
    (ax,) = drawn["paired_differences"].axes  # one route group ('all'), one panel
    assert ax.get_title().startswith("route all")
    # exactly one error bar: the 50 % point with 3 seeds, from -9 to -2
    bars = [c for c in ax.containers if c.__class__.__name__ == "ErrorbarContainer"]
    assert len(bars) == 1
    (segments,) = [lc.get_segments() for lc in bars[0].lines[2]]
    assert len(segments) == 1 and sorted(segments[0][:, 1]) == [-9.0, -2.0]
    labels = _legend_labels(ax)
    assert "ACC - 0 %, n = 1: no interval" in labels
    assert "CACC - ACC, n = 1: no interval" in labels
    assert "CACC - ACC, t 95 % (n ≥ 3)" in labels


def _perf_row(arm: str, share: int, device: str, phase: int, sf_h: float, aog: float) -> dict:
    return {"arm": arm, "share_pct": share, "device": device, "phase": phase, "n_runs": 3,
            "split_failures_per_hour": sf_h, "percent_aog": aog}  # fmt: skip


def test_signal_performance_draws_the_worst_phases_by_arm(drawn, tmp_path):
    # four signal phases; J9 phase 2 never fails and is left out (three panels), the 0 %
    # point starts every arm's line
    rows = [_perf_row("none", 0, d, p, 0.0, 0.1) for d, p in
            (("J1", 1), ("J2", 1), ("J3", 2), ("J9", 2))]  # fmt: skip
    for arm in ("acc", "cacc_base", "cacc_extra"):
        rows += [
            _perf_row(arm, 50, "J2", 1, 16.0, 0.2), _perf_row(arm, 50, "J1", 1, 4.0, 0.5),
            _perf_row(arm, 50, "J3", 2, 9.0, 0.3), _perf_row(arm, 50, "J9", 2, 0.0, 0.9),
        ]  # fmt: skip
    figures.draw_signal_performance(rows, tmp_path)
    fig = drawn["signal_performance"]
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0::2] == [f"{d}, phase {p}: split failures per hour"
                            for d, p in (("J2", 1), ("J3", 2), ("J1", 1))]  # fmt: skip
    first = fig.axes[0]
    assert _legend_labels(first) == ["ACC (n ≥ 3 runs)", "CACC, base links (n ≥ 3 runs)",
                                     "CACC, extra links (n ≥ 3 runs)"]  # fmt: skip
    for line in first.get_lines():
        assert list(line.get_xdata()) == [0, 50] and list(line.get_ydata()) == [0.0, 16.0]
    aog = fig.axes[1].get_lines()[0]
    assert list(aog.get_ydata()) == pytest.approx([10.0, 20.0])  # percent
