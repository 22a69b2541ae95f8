"""Studies: named experiments, each a record of exactly the batches it consists of.

Every ``acclab reproduce`` command is a study (``table3``, ``penetration``, ``ordering``,
``macro``, ``arterial``, ``arterial-<scenario>`` for an external scenario), and a sweep run
with ``--name`` is one too. A study's record, ``store/studies/<study_id>.json``, lists its
batches with a *role* each (what the batch is within the study, e.g. ``paper_literal`` in
the macro study or ``kind=cacc,share=0.5`` in a sweep), the parameters it was run with and
the command that reproduces it. Tables, figures and the report read the batches of their
study and nothing else.

The study id is the name when the study was run with its default parameters, else the name
plus a digest of the parameters (``penetration-1a2b3c4d``): the figures and the report read
the default study, a user's variant is addressed by its id. Re-running a study at other
code rewrites its record with the new batches; a record whose batches are stale or missing
is reported as such, with the command that recomputes it.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.errors import AcclabError
from pipeline.store import store

_NAME_RE = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,63}$")

# the command that produces each built-in study with its default parameters
STUDY_COMMANDS = {
    "table3": "acclab reproduce throughput",
    "penetration": "acclab reproduce penetration",
    "ordering": "acclab reproduce ordering",
    "macro": "acclab reproduce macro",
    "arterial": "acclab reproduce arterial",
}


@dataclass(frozen=True)
class StudyRecord:
    study_id: str
    name: str
    params: dict[str, Any]
    roles: dict[str, str]  # batch_id -> role, in study order
    command: str
    created_at: str

    @property
    def batch_ids(self) -> list[str]:
        return list(self.roles)


def check_name(name: str) -> str:
    if not _NAME_RE.match(name):
        raise AcclabError(
            f"study name {name!r}: use 1-64 lower-case letters, digits, '.', '_' or '-'"
        )
    return name


def study_id_for(name: str, params: dict[str, Any], defaults: dict[str, Any] | None) -> str:
    """``name`` for the default parameters, else ``name-<8 hex digits of the parameters>``;
    ``defaults`` None (a user's named sweep): always the name, the latest sweep of that name
    replacing the record of an earlier one."""
    check_name(name)
    if defaults is None or params == defaults:
        return name
    body = json.dumps(params, sort_keys=True, separators=(",", ":"), default=str)
    return f"{name}-{hashlib.sha256(body.encode()).hexdigest()[:8]}"


def _folder(data_dir: Path) -> Path:
    return store.store_root(data_dir) / store.STUDIES_DIR


def save(
    data_dir: Path,
    study_id: str,
    name: str,
    params: dict[str, Any],
    roles: dict[str, str],
    command: str,
) -> StudyRecord:
    """Write (or rewrite) a study's record atomically."""
    record = StudyRecord(
        study_id=study_id,
        name=name,
        params=params,
        roles=dict(roles),
        command=command,
        created_at=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    )
    folder = _folder(data_dir)
    folder.mkdir(parents=True, exist_ok=True)
    body = {
        "study_id": record.study_id,
        "name": record.name,
        "params": record.params,
        "batches": [{"batch_id": b, "role": r} for b, r in record.roles.items()],
        "command": record.command,
        "created_at": record.created_at,
    }
    if _same_record(folder / f"{study_id}.json", body):
        return load(data_dir, study_id) or record  # unchanged: a read-only store answers
    tmp = folder / f".tmp-{study_id}-{store.host_name()}-{os.getpid()}.json"
    tmp.write_text(json.dumps(body, indent=2, sort_keys=True, default=str))
    os.replace(tmp, folder / f"{study_id}.json")
    return record


def _same_record(path: Path, body: dict[str, Any]) -> bool:
    """Whether ``path`` already holds ``body`` (its creation time aside)."""
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    new = json.loads(json.dumps(body, default=str))
    if not isinstance(old, dict):
        return False
    return {k: v for k, v in old.items() if k != "created_at"} == {
        k: v for k, v in new.items() if k != "created_at"
    }


def _parse(body: dict) -> StudyRecord:
    return StudyRecord(
        study_id=body["study_id"],
        name=body["name"],
        params=body.get("params", {}),
        roles={b["batch_id"]: b.get("role", "") for b in body["batches"]},
        command=body.get("command", ""),
        created_at=body.get("created_at", ""),
    )


def load(data_dir: Path, study_id: str) -> StudyRecord | None:
    path = _folder(data_dir) / f"{study_id}.json"
    if not path.is_file():
        return None
    try:
        return _parse(json.loads(path.read_text()))
    except (OSError, ValueError, KeyError):
        return None


def all_studies(data_dir: Path) -> list[StudyRecord]:
    folder = _folder(data_dir)
    if not folder.is_dir():
        return []
    out = []
    for path in sorted(folder.glob("*.json")):
        if path.name.startswith("."):
            continue
        try:
            out.append(_parse(json.loads(path.read_text())))
        except (OSError, ValueError, KeyError):
            continue
    return out


@dataclass(frozen=True)
class StudyStatus:
    record: StudyRecord | None
    missing: tuple[str, ...]  # batch ids not in the store (or quarantined)
    stale: tuple[str, ...]  # batch ids computed by other code

    @property
    def ready(self) -> bool:
        return self.record is not None and not self.missing and not self.stale

    def problem(self, study_id: str, command: str | None = None) -> str:
        """One line: why the study cannot be read, and the command that produces it."""
        cmd = command or (self.record.command if self.record else STUDY_COMMANDS.get(study_id))
        how = f"run `{cmd}`" if cmd else "run the study"
        if self.record is None and cmd is None:
            return f"unknown study {study_id!r} (`acclab studies` lists the studies in the store)"
        if self.record is None:
            return f"study {study_id!r} is not in the store: {how}"
        if self.stale:
            return (
                f"study {study_id!r} was computed by other code ({len(self.stale)} of "
                f"{len(self.record.roles)} batches stale): {how} to recompute it"
            )
        return (
            f"study {study_id!r} is incomplete ({len(self.missing)} of "
            f"{len(self.record.roles)} batches missing): {how}"
        )
