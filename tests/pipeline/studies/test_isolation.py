"""Every number names its experiment: a store polluted with ad hoc runs gives exactly the
numbers of a clean store behind every reproduce table, every figure and every report table."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline import studies as study_definitions
from pipeline.analysis import tables
from pipeline.errors import AcclabError
from pipeline.outputs import figures, report
from pipeline.run.runner import build_config, ensure_batch
from pipeline.run.sweep import SweepSpec, run_sweep
from pipeline.sql.catalog import open_catalog
from pipeline.sql.loader import run_sql
from pipeline.store import studies
from pipeline.store.store import STUDIES_DIR, store_root


def pollute(data_dir: Path) -> None:
    """Runs that match the studies' descriptor columns but are other experiments."""
    adhoc = [
        {"model": "gipps", "experiment": "red_light", "duration_s": 30.0},  # short
        {"model": "iidm", "experiment": "free_road", "dt_s": 0.1},  # another dt
        {"model": "helly", "experiment": "red_light", "ordinary": {"tau_s": 1.5, "g_min_m": 4}},
        {"model": "iidm", "experiment": "red_light", "share": 0.5, "placement": "head"},
        {"model": "iidm", "experiment": "free_road", "share": 0.5, "kind": "cacc",
         "placement": "random", "replicates": 4, "seed": 9, "record_every": 1},
        {"model": "gipps", "experiment": "free_road", "a_max_mps2": 1.5, "count_window_s": 30.0},
    ]  # fmt: skip
    for overrides in adhoc:
        ensure_batch(data_dir, "micro", build_config("micro", overrides))
    from simulators.macro.config import PAPER_LITERAL

    for a_max in (0.8, 1.5, 2.5):
        ensure_batch(
            data_dir,
            "macro",
            build_config("macro", {"model": "iidm", "a_max_mps2": a_max, **PAPER_LITERAL}),
        )
    # a second penetration study with other parameters, and a sweep with another tau
    study_definitions.reproduce(data_dir, "penetration", orderings=2, seed=5, workers=1)
    run_sweep(
        data_dir,
        SweepSpec(
            base={"ordinary": {"tau_s": 1.8, "g_min_m": 4.0}, "record_every": 0},
            grid={"model": ["iidm"], "share": [0.0, 0.5], "kind": ["acc", "cacc"]},
            replicates=3,
        ),
        workers=1,
    )


@pytest.fixture(scope="module")
def polluted(tmp_path_factory: pytest.TempPathFactory, study_store, study_store_builder):
    """The clean store's batches, the pollution beside them, then every study reproduced on
    that store: the same batches as reproducing the studies after the pollution (batches are
    named by their config), without simulating them a second time."""
    data_dir = tmp_path_factory.mktemp("polluted") / "data"
    shutil.copytree(study_store.data_dir, data_dir)
    shutil.rmtree(store_root(data_dir) / STUDIES_DIR)  # the records: reproduced below
    pollute(data_dir)
    return study_store_builder(data_dir)


def _figure_data(data_dir: Path, study_ids: dict[str, str], monkeypatch, tmp: Path) -> dict:
    """Every figure's plotted numbers (lines, bands, meshes), not its PNG bytes."""
    captured: dict[str, list[np.ndarray]] = {}

    def save(fig, out_dir, name):
        arrays = []
        for ax in fig.axes:
            for line in ax.get_lines():
                arrays += [np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)]
            for coll in ax.collections:
                arr = coll.get_array()
                if arr is not None:
                    arrays.append(np.ma.filled(np.asarray(arr, float), np.nan))
                if hasattr(coll, "get_coordinates"):  # a mesh: its grid, not a path per cell
                    arrays.append(np.asarray(coll.get_coordinates(), float))
                    continue
                for path in coll.get_paths():
                    arrays.append(np.asarray(path.vertices, float))
        captured[name] = arrays
        return Path(out_dir) / f"{name}.png"

    monkeypatch.setattr(figures, "_save", save)
    result = figures.plot(data_dir, "all", tmp, studies=study_ids)
    # no SUMO study here
    assert {n for n, _ in result.skipped} == {
        "queues", "travel-times", "paired-differences", "signal-performance"
    }  # fmt: skip
    return captured


def _same(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return len(a) == len(b) and all(
        x.shape == y.shape and np.array_equal(x, y, equal_nan=True)
        for x, y in zip(a, b, strict=True)
    )


@pytest.mark.slow
def test_polluted_store_gives_the_clean_numbers(study_store, polluted, monkeypatch, tmp_path):
    clean, dirty = study_store, polluted
    assert clean.studies == dirty.studies
    # the reproduce tables, read from each store's studies
    for study, build in (
        ("table3", tables.table3),
        ("macro", tables.macro_table),
        (clean.studies["penetration"], tables.penetration_table),
    ):
        a = build(open_catalog(clean.data_dir, study=study)).drop_null()
        b = build(open_catalog(dirty.data_dir, study=study)).drop_null()
        assert a.equals(b), study
    # the polluted store really holds more: same descriptor columns, other numbers
    n_clean = open_catalog(clean.data_dir).execute("select count(*) from runs").fetchone()[0]
    n_dirty = open_catalog(dirty.data_dir).execute("select count(*) from runs").fetchone()[0]
    assert n_dirty > n_clean + 50
    # every figure's data
    fa = _figure_data(clean.data_dir, clean.studies, monkeypatch, tmp_path / "a")
    fb = _figure_data(dirty.data_dir, dirty.studies, monkeypatch, tmp_path / "b")
    assert set(fa) == set(fb) and len(fa) == 9
    for name in fa:
        assert _same(fa[name], fb[name]), name
    # every report table
    ra = report.build_report(clean.data_dir, studies=clean.studies, figure_source=None)
    rb = report.build_report(dirty.data_dir, studies=dirty.studies, figure_source=None)
    for ta, tb in zip(ra.tables, rb.tables, strict=True):
        assert (ta.key, ta.rows, ta.not_run) == (tb.key, tb.rows, tb.not_run), ta.key
        # notes are computed from the tables; the n of the runs is the same
        assert ta.note == tb.note, ta.key


def test_a_pooled_cell_splits_into_its_configurations(polluted):
    """The whole polluted store: two configurations of one descriptor cell are two rows."""
    con = open_catalog(polluted.data_dir, notice=None)

    def cell(experiment: str) -> list[tuple[str, int]]:
        rows = run_sql(
            con,
            "select case_id, orderings from penetration where model = 'iidm' and kind = 'cacc' "
            "and share = 0.5 and experiment = $e and placement = 'random' order by orderings",
            params={"e": experiment},
        ).to_pylist()
        return [(r["case_id"], r["orderings"]) for r in rows]

    # free road: the 2- and 3-ordering studies and the 4-replicate ad hoc run
    free = cell("free_road")
    assert sorted(n for _, n in free) == [2, 3, 4] and len({c for c, _ in free}) == 3
    # red light: the two studies and the sweep with another tau (3 orderings, as one study)
    red = cell("red_light")
    assert sorted(n for _, n in red) == [2, 3, 3] and len({c for c, _ in red}) == 3


def test_unknown_and_stale_studies_are_one_line(study_store, tmp_path):
    with pytest.raises(AcclabError, match="unknown study 'nope'"):
        open_catalog(study_store.data_dir, study="nope")
    # a built-in study not run yet: the command that runs it, derived from its definition
    with pytest.raises(AcclabError, match="run `acclab reproduce ordering`"):
        open_catalog(study_store.data_dir, study="ordering")
    status = studies.StudyStatus(None, (), ())
    assert status.problem("x", "run `y`") == "study 'x' is not in the store: run `y`"
