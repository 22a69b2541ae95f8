"""Study records: named experiments, each a record of exactly the batches it consists of.

A study is declared once, in ``pipeline.studies`` (the paper's ``table3``, ``penetration``,
``ordering``, ``macro`` and ``arterial``, and a user's named sweep); running it writes its
record, ``store/studies/<study_id>.json``: the definition's name and the parameters it ran
with, and its batches with a *role* each (what the batch is within the study, e.g.
``paper_literal/iidm/1.5`` in the macro study or ``kind=cacc,share=0.5`` in a sweep). The
command that reproduces a study is derived from its definition and parameters by
``pipeline.studies``; the store keeps no command lines. Tables, figures and the report read
the batches of their study and nothing else.

The study id is the name when the study was run with its definition's default parameters,
else the name plus a digest of the parameters (``penetration-1a2b3c4d``). Re-running a study
at other code rewrites its record with the new batches; a record is never replaced by the
record of another definition. A record whose batches are stale or missing is reported as
such, with the command that recomputes it.

Every record is validated by its schema (:class:`StudyRecord`) before use: one that does not
parse (not JSON, JSON of another shape, a file written over it) is set aside in
``store/.quarantine/`` with one line on stderr naming it, and every other record and command
keeps working.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from pipeline.errors import AcclabError, one_line
from pipeline.store import store

_NAME_RE = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,63}$")
_ID_RE = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,127}$")


class BatchRole(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    batch_id: str = Field(min_length=1)
    role: str = ""


class StudyRecord(BaseModel):
    """The schema of ``store/studies/<study_id>.json``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    study_id: str = Field(pattern=_ID_RE.pattern)
    name: str = Field(min_length=1)
    definition: str = Field(min_length=1)  # a name of pipeline.studies.DEFINITIONS
    params: dict[str, Any] = Field(default_factory=dict)
    batches: list[BatchRole] = Field(min_length=1)
    created_at: str = ""
    command: str | None = None  # records written before commands were derived: ignored

    @model_validator(mode="before")
    @classmethod
    def _legacy(cls, body: Any) -> Any:
        """A record written before it named its definition: a sweep's command says so,
        a built-in study's name is its definition's (``arterial-<scenario>`` too)."""
        if isinstance(body, dict) and "definition" not in body and "command" in body:
            name = str(body.get("name", ""))
            sweep = "sweep" in str(body["command"]).split()[:2] or ".sweep(" in body["command"]
            body = {**body, "definition": "sweep" if sweep else name.split("-")[0]}
        return body

    @property
    def roles(self) -> dict[str, str]:
        """batch_id -> role, in study order."""
        return {b.batch_id: b.role for b in self.batches}

    @property
    def batch_ids(self) -> list[str]:
        return [b.batch_id for b in self.batches]


# The layer that defines the studies (pipeline.studies) tells the store how a study is
# produced: advice(data_dir, study_id, record) is the sentence "run `...`" (or None). The
# store itself knows records, never command lines.
Advice = Callable[[Path, str, "StudyRecord | None"], str | None]
_advice: list[Advice] = []


def set_advice(advice: Advice) -> None:
    _advice[:] = [advice]


def advice_for(data_dir: Path, study_id: str, record: StudyRecord | None) -> str | None:
    return _advice[0](data_dir, study_id, record) if _advice else None


def check_name(name: str) -> str:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise AcclabError(
            f"study name {name!r}: use 1-64 lower-case letters, digits, '.', '_' or '-', "
            "starting with a letter or digit"
        )
    return name


def check_id(study_id: str) -> str:
    if not isinstance(study_id, str) or not _ID_RE.match(study_id):
        raise AcclabError(
            f"study id {study_id!r}: ids are lower-case letters, digits, '.', '_' and '-' "
            "(`acclab studies` lists them)"
        )
    return study_id


def params_digest(params: dict[str, Any]) -> str:
    body = json.dumps(params, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(body.encode()).hexdigest()[:8]


def study_id_for(name: str, params: dict[str, Any], defaults: dict[str, Any] | None) -> str:
    """``name`` for the default parameters, else ``name-<8 hex digits of the parameters>``;
    ``defaults`` None (a user's named sweep): always the name, the latest sweep of that name
    replacing the record of an earlier one."""
    check_name(name)
    if defaults is None or params == defaults:
        return name
    return f"{name}-{params_digest(params)}"


def _folder(data_dir: Path) -> Path:
    return store.store_root(data_dir) / store.STUDIES_DIR


def save(
    data_dir: Path,
    study_id: str,
    name: str,
    definition: str,
    params: dict[str, Any],
    roles: dict[str, str],
) -> StudyRecord:
    """Write (or rewrite) a study's record atomically. A record of the same id written by
    another definition (a user's sweep named like a built-in study's id, say) is never
    replaced: that is an error."""
    record = _validated(
        {
            "study_id": check_id(study_id),
            "name": name,
            "definition": definition,
            "params": json.loads(json.dumps(params, default=str)),
            "batches": [{"batch_id": b, "role": r} for b, r in roles.items()],
            "created_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        }
    )
    existing = load(data_dir, study_id)
    if existing is not None and existing.definition != definition:
        raise AcclabError(
            f"study {study_id!r} in the store is a study of kind {existing.definition!r}, "
            f"not {definition!r}: choose another name"
        )
    unchanged = {"created_at", "command"}
    if existing is not None and existing.model_dump(exclude=unchanged) == record.model_dump(
        exclude=unchanged
    ):
        return existing  # the same record: nothing to write (a read-only store answers)
    folder = _folder(data_dir)
    folder.mkdir(parents=True, exist_ok=True)
    body = record.model_dump(mode="json", exclude={"command"})
    tmp = folder / f".tmp-{study_id}-{store.host_name()}-{os.getpid()}.json"
    tmp.write_text(json.dumps(body, indent=2, sort_keys=True))
    os.replace(tmp, folder / f"{study_id}.json")
    return record


def _validated(body: Any) -> StudyRecord:
    try:
        return StudyRecord.model_validate(body)
    except ValidationError as exc:
        raise AcclabError(f"not a study record: {one_line(exc)}") from None


_shown: set[str] = set()


def _notice(message: str) -> None:
    if message not in _shown:
        _shown.add(message)
        print(f"acclab: {message}", file=sys.stderr)


def _read(data_dir: Path, path: Path) -> StudyRecord | None:
    """The record in ``path``, or None after setting a record that does not parse aside
    (one line on stderr naming it; a read-only store keeps it where it is)."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        problem = f"unreadable ({getattr(exc, 'strerror', None) or type(exc).__name__})"
    else:
        try:
            record = _validated(json.loads(text))
        except ValueError as exc:  # JSONDecodeError is a ValueError
            problem = f"invalid JSON ({' '.join(str(exc).split())[:80]})"
        except AcclabError as exc:
            problem = str(exc)
        else:
            if record.study_id == path.stem:
                return record
            problem = f"it holds study {record.study_id!r}"
    where = f"store/{store.STUDIES_DIR}/{path.name}"
    try:
        target = _quarantine(data_dir, path, problem)
        _notice(
            f"study record {where} is not valid ({problem}); set aside as "
            f"store/{store.QUARANTINE_DIR}/{target.name}; re-running the study writes it again"
        )
    except OSError:
        _notice(f"study record {where} is not valid ({problem}); it is ignored")
    return None


def _quarantine(data_dir: Path, path: Path, reason: str) -> Path:
    folder = store.store_root(data_dir) / store.QUARANTINE_DIR
    folder.mkdir(parents=True, exist_ok=True)
    stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%S")
    target = folder / f"study-{path.stem}-{stamp}-{os.getpid()}"
    target.mkdir()
    os.rename(path, target / path.name)
    (target / "reason.txt").write_text(reason + "\n")
    return target


def load(data_dir: Path, study_id: str) -> StudyRecord | None:
    if not _ID_RE.match(study_id):
        return None
    path = _folder(data_dir) / f"{study_id}.json"
    if not path.is_file():
        return None
    return _read(data_dir, path)


def all_studies(data_dir: Path) -> list[StudyRecord]:
    folder = _folder(data_dir)
    if not folder.is_dir():
        return []
    out = []
    for path in sorted(folder.glob("*.json")):
        if path.name.startswith("."):
            continue
        record = _read(data_dir, path)
        if record is not None:
            out.append(record)
    return out


@dataclass(frozen=True)
class StudyStatus:
    record: StudyRecord | None
    missing: tuple[str, ...]  # batch ids not in the store (or quarantined)
    stale: tuple[str, ...]  # batch ids computed by other code

    @property
    def ready(self) -> bool:
        return self.record is not None and not self.missing and not self.stale

    def problem(self, study_id: str, how: str | None = None) -> str:
        """One line: why the study cannot be read, and (``how``) what produces it."""
        if self.record is None and how is None:
            return f"unknown study {study_id!r} (`acclab studies` lists the studies in the store)"
        how = how or "run the study"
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
