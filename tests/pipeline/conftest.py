"""A small store of real studies shared by the figure, report and study tests."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from pipeline.commands import reproduce
from pipeline.store import studies

ORDERINGS = 3  # a small penetration study, read in place of the default one


@dataclass(frozen=True)
class StudyStore:
    data_dir: Path
    studies: dict[str, str]  # study name -> the id of the variant in this store


def build_study_store(data_dir: Path) -> StudyStore:
    """The table3 and macro studies and a 3-ordering penetration study."""
    reproduce.reproduce_throughput(data_dir)
    reproduce.reproduce_macro(data_dir)
    reproduce.reproduce_penetration(data_dir, orderings=ORDERINGS, workers=1)
    pid = studies.study_id_for(
        "penetration",
        {**reproduce.PENETRATION_DEFAULTS, "orderings": ORDERINGS},
        reproduce.PENETRATION_DEFAULTS,
    )
    return StudyStore(data_dir, {"penetration": pid})


@pytest.fixture(scope="session")
def study_store(tmp_path_factory: pytest.TempPathFactory) -> StudyStore:
    return build_study_store(tmp_path_factory.mktemp("studies"))


@pytest.fixture(scope="session")
def study_store_builder():
    """The builder itself, for tests that make a second store (tests cannot import conftest
    under --import-mode=importlib)."""
    return build_study_store
