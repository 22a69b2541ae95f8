"""The studies: every experiment of the paper declared once, one module each.

``table3``, ``penetration``, ``ordering``, ``macro`` and ``arterial`` are the paper's; a
user's named sweep (``sweep``) is a study of the same kind. Each module's ``DEFINITION``
(:class:`pipeline.studies.base.StudyDefinition`) holds the study's parameters and their
defaults, the batches it runs, the named views its tables read, its figures and report
sections and its command. :func:`reproduce` is the one function that runs a study:
``acclab reproduce NAME``, ``acclab.Store.reproduce(NAME)`` and ``acclab sweep --name``
call it, and the CLI's printers only print what it returns. The report and the figures read
a study's tables through the same ``read`` functions (``pipeline.analysis.tables``).

The store's study records hold a definition's name and its parameters; the command shown
by ``acclab studies`` and in every "run ..." hint is derived from them here
(:func:`command_for`).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from pipeline.errors import AcclabError
from pipeline.store import studies as records
from pipeline.studies import arterial, macro, ordering, penetration, sweep, table3
from pipeline.studies.base import Progress, StudyDefinition, StudyRun, run_study

__all__ = [
    "DEFINITIONS",
    "PAPER_STUDIES",
    "StudyDefinition",
    "StudyRun",
    "check_study_map",
    "check_sweep_name",
    "command_for",
    "definition",
    "reproduce",
    "run_named_sweep",
]

DEFINITIONS: dict[str, StudyDefinition] = {
    d.name: d
    for d in (
        table3.DEFINITION,
        penetration.DEFINITION,
        ordering.DEFINITION,
        macro.DEFINITION,
        arterial.DEFINITION,
        sweep.DEFINITION,
    )
}
# the paper's studies, by definition name, in the paper's order
PAPER_STUDIES: tuple[str, ...] = ("table3", "penetration", "ordering", "macro", "arterial")
# what ``acclab reproduce`` calls each one (its verb), when it differs from the name
_VERBS = {DEFINITIONS[n].verb.split()[-1]: n for n in PAPER_STUDIES}


def definition(name: str) -> StudyDefinition:
    """A paper study by its name (``table3``) or its ``reproduce`` verb (``throughput``)."""
    key = _VERBS.get(name, name)
    if key not in PAPER_STUDIES:
        known = ", ".join(sorted({*PAPER_STUDIES, *_VERBS}))
        raise AcclabError(f"unknown study {name!r} (known: {known})")
    return DEFINITIONS[key]


def reproduce(
    data_dir: Path,
    name: str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    **params: Any,
) -> StudyRun:
    """Run (or reuse) one of the paper's studies with ``params`` (its definition's
    parameters, e.g. ``orderings=10`` or ``seeds=(1, 2)``), record it, read its tables."""
    chosen = definition(name)
    return run_study(
        data_dir, chosen, chosen.parse(params), workers=workers, scheduler=scheduler,
        progress=progress,
    )  # fmt: skip


def check_sweep_name(name: str) -> str:
    """A user's study name: well formed, and none of the paper's: not a built-in name, not
    a variant's id (``penetration-1a2b3c4d``), not an arterial study's (``arterial-...``,
    named after its scenario)."""
    records.check_name(name)
    for reserved in PAPER_STUDIES:
        variant = re.fullmatch(rf"{reserved}-[0-9a-f]{{8}}", name)
        if name == reserved or variant or name.startswith(f"{arterial.DEFINITION.name}-"):
            raise AcclabError(
                f"study name {name!r} is reserved for the built-in study {reserved!r} and its "
                "variants: choose another --name"
            )
    return name


def run_named_sweep(
    data_dir: Path,
    spec_values: dict[str, Any],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
) -> StudyRun:
    """A named sweep as a study (``spec_values``: name, simulator, base, grid, replicates)."""
    check_sweep_name(spec_values.get("name", ""))
    chosen = DEFINITIONS["sweep"]
    return run_study(
        data_dir, chosen, chosen.parse(spec_values), workers=workers, scheduler=scheduler,
        progress=progress, read=False,
    )  # fmt: skip


def command_for(record: records.StudyRecord) -> str:
    """The command that reproduces a recorded study, from its definition and parameters."""
    chosen = DEFINITIONS.get(record.definition)
    if chosen is None:
        return ""
    params = chosen.params.model_construct(**record.params)
    if chosen.name == "sweep":
        params = chosen.params.model_construct(**{**record.params, "name": record.name})
    try:
        return chosen.command(params)
    except (AttributeError, KeyError, TypeError, ValueError):
        return ""


def _advice(data_dir: Path, study_id: str, record: records.StudyRecord | None) -> str | None:
    """The sentence that says how to produce a study (pipeline.store.studies asks)."""
    if record is not None:
        command = command_for(record)
        return f"run `{command}`" if command else None
    if study_id not in PAPER_STUDIES:
        return None
    command = DEFINITIONS[study_id].command(DEFINITIONS[study_id].params())
    variants = _variants(data_dir, study_id)
    if not variants:
        return f"run `{command}`"
    if len(variants) == 1:
        read = f"--study {study_id}={variants[0]}"
    else:
        shown = ", ".join(variants[:3]) + (", ..." if len(variants) > 3 else "")
        read = f"--study {study_id}=ID (ID one of {shown})"
    return (
        f"read the {study_id} study in the store with {read}, or run `{command}` (the full study)"
    )


def _variants(data_dir: Path, name: str) -> list[str]:
    """The ids of the recorded studies of definition ``name`` (its variants)."""
    try:
        found = records.all_studies(data_dir)
    except OSError:
        return []
    return [r.study_id for r in found if r.definition == name]


def check_study_map(data_dir: Path, mapping: dict[str, str] | None) -> dict[str, str] | None:
    """``--study NAME=ID`` of plot and report, checked before anything is drawn or written:
    NAME is a study the figures or the report read, ID a recorded study of that kind."""
    if not mapping:
        return mapping
    readers = [n for n in PAPER_STUDIES if DEFINITIONS[n].figures or DEFINITIONS[n].report_sections]
    for name, study_id in mapping.items():
        if name not in readers:
            raise AcclabError(
                f"--study {name}={study_id}: {name!r} is no study the figures or the report "
                f"read (they read {', '.join(readers)})"
            )
        record = records.load(data_dir, study_id)
        if record is None:
            raise AcclabError(
                f"--study {name}={study_id}: no study {study_id!r} in the store "
                "(`acclab studies` lists them)"
            )
        if record.definition != name:
            raise AcclabError(
                f"--study {name}={study_id}: {study_id!r} is a study of kind "
                f"{record.definition!r}, not {name!r}"
            )
    return mapping


records.set_advice(_advice)
