"""A user's named sweep: a study of the same kind as the paper's.

``acclab sweep ... --name NAME`` (or ``acclab.Store.sweep(..., name=NAME)``) is the
definition ``sweep`` with the sweep's spec (simulator, base, grid, replicates) as its
parameters: its record lists the sweep's batches with their grid points as roles, its
command is derived from the spec, and ``--study NAME`` selects exactly its runs. Its id is
the name the user chose (re-running a changed spec under the same name replaces the record
of the earlier one); the names of the built-in studies, and their variants' ids, are
reserved (:func:`pipeline.studies.check_sweep_name`).
"""

from __future__ import annotations

import json
from typing import Any

from pydantic import Field, model_validator

from pipeline.run.assignments import format_set
from pipeline.run.sweep import SweepSpec
from pipeline.studies.base import Execution, Plan, StudyDefinition, StudyParams


class SweepParams(StudyParams):
    name: str = Field("sweep", description="the study's name, chosen by the user")
    simulator: str = "micro"
    base: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    replicates: int | None = Field(None, ge=1)

    @model_validator(mode="before")
    @classmethod
    def _one_value_is_base(cls, values: Any) -> Any:
        """A grid axis of one value is a base value (``--set model=iidm`` on the CLI, or
        ``base={"model": "iidm"}`` in Python: the same sweep, the same record)."""
        if not isinstance(values, dict) or not isinstance(values.get("grid"), dict):
            return values
        grid = dict(values["grid"])
        base = dict(values.get("base") or {})
        for key, axis in list(grid.items()):
            if isinstance(axis, list) and len(axis) == 1:
                base[key] = grid.pop(key)[0]
        return {**values, "base": base, "grid": grid}

    def spec(self) -> SweepSpec:
        return SweepSpec(
            simulator=self.simulator, base=self.base, grid=self.grid,
            replicates=self.replicates, name=self.name,
        )  # fmt: skip

    def record(self) -> dict[str, Any]:
        return json.loads(self.spec().canonical_json())


def plan(execution: Execution, params: SweepParams) -> Plan:
    spec = params.spec()
    result = execution.sweep(spec, execution.progress)
    roles = {
        b: ",".join(f"{k}={p[k]}" for k in spec.grid) or params.name
        for p, b in zip(spec.points(), result.batch_ids, strict=True)
    }
    return Plan(roles, result)


def flags(params: SweepParams) -> list[str]:
    out = [params.simulator]
    out += [format_set(k, v) for k, v in sorted(params.base.items())]
    for key, values in params.grid.items():
        text = ",".join(json.dumps(v) if not isinstance(v, str) else v for v in values)
        out.append(f"--set {key}={text}")
    if params.replicates is not None:
        out.append(f"--replicates {params.replicates}")
    out.append(f"--name {params.name}")
    return out


DEFINITION = StudyDefinition(
    name="sweep",
    verb="sweep",
    params=SweepParams,
    plan=plan,
    read=lambda _con, _study_id: {},  # its tables are read by name: --study NAME
    views=("runs",),
    flags=flags,
    study_name=lambda params: params.name,
    variants=False,
)
