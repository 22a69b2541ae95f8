"""The process tree of a sweep, read from /proc (Linux), for the signal and kill tests."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (``/proc/<pid>/task/*/children``, recursively)."""
    found, todo = [], [pid]
    while todo:
        for children in Path(f"/proc/{todo.pop()}/task").glob("*/children"):
            try:
                kids = [int(k) for k in children.read_text().split()]
            except OSError:
                kids = []
            found += kids
            todo += kids
    return found


def _running(pid: int) -> bool:
    """Alive and not a zombie (a zombie has exited; only its exit status is left)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


@pytest.fixture
def procs() -> SimpleNamespace:
    """``procs.descendants(pid)`` and ``procs.running(pid)`` (tests cannot import a conftest
    under --import-mode=importlib, so the helpers come as a fixture)."""
    return SimpleNamespace(descendants=_descendants, running=_running)
