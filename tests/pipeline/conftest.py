"""A small store of real studies shared by the figure, report and study tests."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pytest

from pipeline import studies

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
def study_store(shared_build) -> StudyStore:
    """Built once per session (every worker reads it; tests that change it copy it)."""

    def build(directory: Path) -> None:
        built = build_study_store(directory / "data")
        (directory / "studies.json").write_text(json.dumps(built.studies))

    directory = shared_build("study-store", build)
    return StudyStore(directory / "data", json.loads((directory / "studies.json").read_text()))


@pytest.fixture(scope="session")
def study_store_builder():
    """The builder itself, for tests that make a second store (tests cannot import conftest
    under --import-mode=importlib)."""
    return build_study_store
