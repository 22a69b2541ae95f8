"""The HTML report holds every table and figure, and its numbers are what the SQL returns."""

from __future__ import annotations

import base64
import re
import shutil
from pathlib import Path

import duckdb
import pytest

from pipeline.outputs import figures, report
from pipeline.sql.catalog import connect_tables


@pytest.fixture(scope="module")
def built(study_store, study_figures) -> report.Report:
    """The report of the study store; its ``plot all`` is the session's one (the same call,
    the same PNGs), so :func:`report.report_figures` is what is tested here, not matplotlib."""

    def plot_once(data_dir, name, out_dir, *, where=None, studies=None, progress=None):
        assert (data_dir, name, where, studies) == (
            study_store.data_dir, "all", None, study_store.studies
        )  # fmt: skip
        paths = []
        for path in study_figures.paths:
            paths.append(Path(out_dir) / path.name)
            shutil.copyfile(path, paths[-1])
        return figures.PlotResult(paths, list(study_figures.skipped))

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(figures, "plot", plot_once)
        return report.build_report(study_store.data_dir, studies=study_store.studies)


@pytest.fixture(scope="module")
def page(built: report.Report) -> str:
    return report.render_html(built)


def _table(built: report.Report, key: str) -> report.ReportTable:
    return next(t for t in built.tables if t.key == key)


@pytest.mark.slow
def test_every_paper_table_is_in_the_report(built: report.Report, page: str) -> None:
    keys = [t.key for t in built.tables]
    for key in ("table1", "table2", "table3", "table4", "table5", "table6", "table7"):
        assert key in keys
        assert f'id="{key}"' in page
    # no SUMO runs here: the travel-time tables are listed as not run, with the paper's values
    for key in ("table6", "table7"):
        assert _table(built, key).not_run
    assert page.count("not run") >= 2
    assert ">711<" in page and ">508<" in page


# the paper's Table 3 as printed (vehicles through the first signal in 60 s: gipps, iidm, helly)
PAPER_TABLE3 = {
    (0.8, "free_road"): (23, 20, 20),
    (0.8, "red_light"): (20, 19, 20),
    (1.5, "free_road"): (26, 23, 22),
    (1.5, "red_light"): (22, 21, 21),
    (2.5, "free_road"): (27, 24, 23),
    (2.5, "red_light"): (22, 22, 22),
}


def test_table3_beside_the_paper(built: report.Report, page: str) -> None:
    t3 = _table(built, "table3")
    assert t3.not_run is None and len(t3.rows) == 6
    ours = {(row[0], row[1]): [row[3 + 2 * k] for k in range(3)] for row in t3.rows}
    assert report.published.TABLE3_ROWS == PAPER_TABLE3  # the home holds the printed table
    for (a_max, exp), paper in PAPER_TABLE3.items():
        row = next(row for row in t3.rows if (row[0], row[1]) == (a_max, exp))
        assert row[2:8:2] == list(paper)
        if (a_max, exp) == (1.5, "red_light"):
            # the one cell that differs (pipeline/errata.md): Gipps 21, the paper 22
            assert ours[(a_max, exp)] == [21, *paper[1:]]
        else:
            assert ours[(a_max, exp)] == list(paper)
    assert sum(int(r[-1].split("/")[0]) for r in t3.rows) == 17
    # the note is computed from the table, and says so for this very cell
    assert "17 of 18 cells equal the paper" in t3.note
    assert "Gipps, red light, a_max 1.5: 21 where the paper prints 22" in t3.note
    # the HTML shows the same cells, in order
    html3 = page[page.index('id="table3"') : page.index('id="table4"')]
    cells = re.findall(r"<tr>(.*?)</tr>", html3)[1:]
    for row, html_row in zip(t3.rows, cells, strict=True):
        values = re.findall(r"<td[^>]*>([^<]*)</td>", html_row)
        assert values[2:8] == [str(v) for v in row[2:8]]


def test_share_and_equilibrium_tables(built: report.Report) -> None:
    share = _table(built, "throughput_share")
    rows = {(r[0], r[1], r[2]): r for r in share.rows}
    # share 0 is Table 3's a_max 1.5 row: (gipps, iidm, helly) = (21, 21, 21) red light
    assert rows[("red_light", "acc", 0)][3:6] == [21.0, 21.0, 21.0]
    assert rows[("free_road", "cacc", 0)][3:6] == [26.0, 23.0, 22.0]
    assert rows[("red_light", "cacc", 50)][6] == 3  # orderings of this small study
    # 100 % CACC, red light: 36 veh/min for every model (README, the paper's figure)
    assert rows[("red_light", "cacc", 100)][3:6] == [36.0, 36.0, 36.0]
    eq = _table(built, "equilibrium")
    assert [r[2] for r in eq.rows] == pytest.approx([1440.0, 2400.0, 3000.0])


def test_parameter_tables_read_the_run_configs(built: report.Report) -> None:
    t5 = {r[0]: r for r in _table(built, "table5").rows}
    assert t5["CACC τ (s)"][2] == [0.8]
    t1 = {r[0]: r for r in _table(built, "table1").rows}
    assert t1["maximal acceleration a_max (m/s²)"][2] == [0.8, 1.5, 2.5]
    t4 = {r[0]: r for r in _table(built, "table4").rows}
    assert t4["jam density ρ_J (veh/m)"][2] == [pytest.approx(1 / 9)]


def test_every_figure_is_embedded_or_listed(built: report.Report, page: str) -> None:
    assert [f.name for f in built.figures] == list(figures.FIGURES)
    drawn = [f for f in built.figures if f.png is not None]
    assert {f.name for f in drawn} >= {
        "trajectories-free",
        "detector-red",
        "amax",
        "throughput-share",
        "macro-contours",
    }
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert len(images) == len(drawn)
    for img, fig in zip(images, drawn, strict=True):
        assert base64.b64decode(img) == fig.png
    for f in built.figures:
        assert f'id="fig-{f.name}"' in page
        if f.png is None:
            assert f.not_run and "\n" not in f.not_run


def test_report_is_self_contained(study_store, built: report.Report, tmp_path: Path) -> None:
    (tmp_path / "r").mkdir()
    path = report.write_report(study_store.data_dir, tmp_path / "r" / "report.html", built=built)
    text = path.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    srcs = re.findall(r'(?:src|href)="([^"#][^"]*)"', text)
    assert all(s.startswith("data:") for s in srcs)
    assert "Runs in the catalog" in text and "code version" in text
    assert "Errata and facts" in text and "rescales each vehicle" in text
    assert "Choices of the figures" in text and "first ten vehicles" in text.lower()
    assert "<img" in text and "--no-figures" not in text  # drawn: no notice of leaving out


def test_empty_catalog_gives_a_report_of_not_run(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    built = report.build_report(tmp_path / "empty")
    assert "acclab reproduce throughput" in _table(built, "table3").not_run
    assert "acclab reproduce arterial" in _table(built, "table6").not_run
    assert all(f.png is None for f in built.figures)
    assert "not run" in report.render_html(built)


def test_markdown_to_html() -> None:
    out = report.markdown_to_html("# T\n## S\n- a `x`\n  more\n- **b**\n\npara")
    assert "<h3>T</h3>" in out and "<h4>S</h4>" in out
    assert "<li>a <code>x</code> more</li>" in out and "<strong>b</strong>" in out
    assert "<p>para</p>" in out


def _sumo_con() -> duckdb.DuckDBPyConnection:
    """A hand-made SUMO catalog: four runs, two vehicles per route each, one signal."""
    import json

    import pyarrow as pa

    from eventlog.schema import RUNS_SCHEMA, events_schema, steps_schema

    runs, events, steps = [], [], []
    cases = (
        ("s0", "acc", 0.0, "base"),
        ("a25", "acc", 0.25, "base"),
        ("c25", "cacc", 0.25, "base"),
        ("c25x", "cacc", 0.25, "extra"),
    )
    for n, (run_id, kind, share, links) in enumerate(cases):
        row = {f.name: None for f in RUNS_SCHEMA}
        row.update(
            run_id=run_id,
            batch_id=run_id,
            simulator="sumo",
            scenario="nb",
            model="idm",
            kind=kind,
            share=share,
            created_at="now",
            code_version="test",
            seed=1,
            config_json=json.dumps({"platoon_links": links}),
        )
        runs.append(row)
        for k, (route, vt) in enumerate(
            (("A", "ordinary"), ("A", kind), ("B", "ordinary"), ("B", kind))
        ):
            vt = "ordinary" if share == 0 else vt
            depart = 10.0 * k
            events.append(
                dict(
                    run_id=run_id,
                    t=depart,
                    kind="depart",
                    source=None,
                    veh_id=k,
                    vtype=vt,
                    v=None,
                    gap=None,
                    detail=f"route={route};class={vt};scheduled_s={depart - 1}",
                )
            )
            travel = (700.0 if route == "A" else 600.0) - 10 * n - (5 if vt != "ordinary" else 0)
            events.append(
                dict(
                    run_id=run_id,
                    t=depart + travel,
                    kind="arrive",
                    source=None,
                    veh_id=k,
                    vtype=vt,
                    v=None,
                    gap=None,
                    detail=None,
                )
            )
        events.append(
            dict(
                run_id=run_id,
                t=0.0,
                kind="signal",
                source="tls1",
                veh_id=None,
                vtype=None,
                v=None,
                gap=None,
                detail="phase=0;state=GGrr;in=e1;links=e1,e1,c2,c3",
            )
        )
        for t in range(0, 60, 10):
            steps.append(
                dict(
                    run_id=run_id,
                    t=float(t),
                    veh_id=0,
                    vtype="ordinary",
                    edge="e1",
                    lane="e1_0",
                    x=1.0,
                    v=0.0 if t < 30 else 5.0,
                    a=0.0,
                    gap=None,
                    leader_id=None,
                    cf_mode=None,
                    platoon_id=None,
                    platoon_role=None,
                )
            )
    return connect_tables(
        pa.Table.from_pylist(runs, schema=RUNS_SCHEMA),
        events=pa.Table.from_pylist(events, schema=events_schema()),
        steps=pa.Table.from_pylist(steps, schema=steps_schema()),
    )


def test_travel_time_figure_bars_are_the_hand_made_cells(tmp_path: Path, monkeypatch) -> None:
    """The travel-times figure of the log above plots the hand-computed means (run n: 700 -
    10 n on route A, 600 - 10 n on B, 5 s less for an equipped vehicle)."""
    drawn = {}
    monkeypatch.setattr(figures, "_save", lambda fig, out, name: drawn.setdefault(name, fig))
    figures.travel_times(_sumo_con(), tmp_path)
    route_a, route_b = drawn["travel_times"].axes
    # bars: (ACC, CACC) x (ordinary, equipped, all), each over the shares (0, 25) %
    heights_a = [p.get_height() for p in route_a.patches]
    assert heights_a[:2] == [700.0, 690.0]  # ACC ordinary: run s0, run a25
    assert heights_a[3] == 685.0 and heights_a[5] == 687.5  # ACC equipped, all at 25 %
    assert heights_a[6:8] == [700.0, 680.0]  # CACC ordinary: s0, c25 (base links)
    assert [p.get_height() for p in route_b.patches][:2] == [600.0, 590.0]


def test_travel_time_tables_from_a_hand_made_log(tmp_path: Path) -> None:
    """Expected cells computed by hand from the log above: run n has travel times
    700 - 10 n (route A) and 600 - 10 n (route B), 5 s less for an equipped vehicle."""
    con = _sumo_con()
    t6, t7 = report.travel_time_tables(con)
    assert t6.not_run is None and t7.not_run is None
    rows6 = {(r[0], r[1]): r for r in t6.rows}
    # columns: share, class, then (paper, ours) for A ACC, A CACC, B ACC, B CACC
    assert rows6[(0, "ordinary")][3] == 700.0 and rows6[(0, "ordinary")][7] == 600.0
    assert rows6[(25, "ordinary")][3] == 690.0  # run a25 (n = 1)
    assert rows6[(25, "[C]ACC")][3] == 685.0
    assert rows6[(25, "all")][3] == 687.5
    assert rows6[(25, "[C]ACC")][5] == 675.0  # run c25 (n = 2), base links
    assert rows6[(25, "all")][9] == pytest.approx((580.0 + 575.0) / 2)
    assert rows6[(50, "all")][3] is None  # not run
    rows7 = {(r[0], r[1]): r for r in t7.rows}
    assert rows7[(25, "[C]ACC")][3] == 675.0  # original links: c25
    assert rows7[(25, "[C]ACC")][5] == 665.0  # additional links: c25x (n = 3)
    assert rows7[(25, "ordinary")][5] == 670.0
    for draw in (figures.queue_dynamics, figures.travel_times, figures.paired_differences):
        path = draw(con, tmp_path)
        assert path.is_file() and path.stat().st_size > 10_000


def test_tables_6_and_7_beside_the_paper_with_n_per_cell() -> None:
    """pipeline.analysis.tables' beside-paper tables over the hand-made log: our cells as
    computed by hand above, the paper's typed here from its Tables 6 and 7 (the 0 % row is
    the paper's ordinary vehicles, beside our ordinary and all rows), n = the runs behind
    each cell."""
    from pipeline.analysis import tables

    out = tables._arterial_sql_tables(_sumo_con())
    t6 = {(r["share_pct"], r["class"]): r for r in out["table6_beside_paper"].to_pylist()}
    for cls in ("ordinary", "all"):
        row = t6[(0, cls)]
        assert (row["paper_a_acc_s"], row["paper_b_cacc_s"]) == (711, 622)
        assert row["a_acc_s"] == 700.0 and row["b_acc_s"] == 600.0
    row = t6[(25, "equipped")]
    assert (row["paper_a_acc_s"], row["paper_a_cacc_s"], row["paper_b_acc_s"]) == (691, 688, 604)
    assert row["a_acc_s"] == 685.0 and row["a_cacc_s"] == 675.0
    assert (row["n_runs_acc"], row["n_runs_cacc"]) == (1, 1)
    assert t6[(25, "all")]["paper_b_cacc_s"] == 605
    t7 = {(r["share_pct"], r["class"]): r for r in out["table7_beside_paper"].to_pylist()}
    row = t7[(25, "cacc")]
    paper_cells = (row["paper_a_base_s"], row["paper_a_extra_s"], row["paper_b_extra_s"])
    assert paper_cells == (688, 686, 599)
    assert row["a_base_s"] == 675.0 and row["a_extra_s"] == 665.0
    assert (row["n_runs_base"], row["n_runs_extra"]) == (1, 1)
    assert t7[(25, "ordinary")]["paper_b_base_s"] == 607
