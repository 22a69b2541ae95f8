"""A small store of real studies shared by the figure, report and study tests."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

from pipeline import studies

if TYPE_CHECKING:
    from pipeline.outputs.figures import PlotResult

ORDERINGS = 3  # a small penetration study, read in place of the default one


@dataclass(frozen=True)
class StudyStore:
    data_dir: Path
    studies: dict[str, str]  # study name -> the id of the variant in this store


def build_study_store(data_dir: Path) -> StudyStore:
    """The table3 and macro studies and a 3-ordering penetration study."""
    studies.reproduce(data_dir, "table3")
    studies.reproduce(data_dir, "macro")
    run = studies.reproduce(data_dir, "penetration", orderings=ORDERINGS, workers=1)
    return StudyStore(data_dir, {"penetration": run.study_id})


@pytest.fixture(scope="session")
def study_store(shared_build, table3_store: Path) -> StudyStore:
    """Built once per session (every worker reads it; tests that change it copy it), on a
    copy of the session's table3 store (its table3 study is then answered from the store)."""

    def build(directory: Path) -> None:
        shutil.copytree(table3_store, directory / "data")
        built = build_study_store(directory / "data")
        (directory / "studies.json").write_text(json.dumps(built.studies))

    directory = shared_build("study-store", build)
    return StudyStore(directory / "data", json.loads((directory / "studies.json").read_text()))


@pytest.fixture(scope="session")
def study_store_builder():
    """The builder itself, for tests that make a second store (tests cannot import conftest
    under --import-mode=importlib)."""
    return build_study_store


@pytest.fixture(scope="session")
def study_figures(study_store: StudyStore, shared_build) -> PlotResult:
    """``figures.plot(study_store.data_dir, "all", ..., studies=study_store.studies)``, drawn
    once per session (matplotlib takes seconds) and read by the figure and report tests."""
    from pipeline.outputs import figures

    def build(directory: Path) -> None:
        result = figures.plot(
            study_store.data_dir, "all", directory / "figures", studies=study_store.studies
        )
        drawn = {"paths": [p.name for p in result.paths], "skipped": result.skipped}
        (directory / "result.json").write_text(json.dumps(drawn))

    directory = shared_build("study-figures", build)
    drawn = json.loads((directory / "result.json").read_text())
    return figures.PlotResult(
        [directory / "figures" / name for name in drawn["paths"]],
        [tuple(pair) for pair in drawn["skipped"]],
    )
