"""The paper's Table 3: vehicles through the first signal in the first 60 s of green.

Gipps, IIDM and Helly x free road and red light x a_max 0.8, 1.5 and 2.5 m/s^2, one run
each. The runs simulate 65 s so that the first vehicle *not* counted is visible too: several
cells sit within half a second of the cut-off (pipeline/errata.md). Every step is recorded
(``record_every = 1``): the trajectory and detector figures read them.
"""

from __future__ import annotations

from typing import Any

from pipeline.analysis import tables
from pipeline.analysis.paper import A_MAX_VALUES, EXPERIMENTS, MODELS
from pipeline.studies.base import Execution, Plan, StudyDefinition, StudyParams

DURATION_S = 65.0  # 60 s counted, and the first vehicle after the cut-off


class Table3Params(StudyParams):
    """Table 3 has no parameters: the paper fixes every one."""


def configs(duration_s: float = DURATION_S) -> list[tuple[str, dict[str, Any]]]:
    """(role, micro config overrides) of the 18 cells, role ``model/experiment/a_max``."""
    return [
        (
            f"{model}/{experiment}/{a_max}",
            {
                "model": model,
                "experiment": experiment,
                "a_max_mps2": a_max,
                "duration_s": duration_s,
                "record_every": 1,
            },
        )
        for a_max in A_MAX_VALUES
        for experiment in EXPERIMENTS
        for model in MODELS
    ]


def plan(execution: Execution, _params: Table3Params) -> Plan:
    return Plan(execution.configs("micro", configs()))


DEFINITION = StudyDefinition(
    name="table3",
    verb="reproduce throughput",
    params=Table3Params,
    plan=plan,
    read=lambda con, _study_id: tables.table3(con),
    views=("throughput", "steps", "headways"),
    figures=("trajectories-free", "trajectories-red", "detector-free", "detector-red", "amax"),
    report_sections=("table1", "table2", "table3"),
)
