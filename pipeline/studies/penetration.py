"""Section 4: throughput against the share of ACC or CACC vehicles.

The paper's 72 cases (3 models x 2 experiments x ACC/CACC x shares 10-90 %) with random
orderings (each vehicle equipped with probability = share, the authors' method), the 100 %
cases (one run each: every ordering is the same) and the 0 % baselines, at a_max 1.5.
Read: median and quartiles per case beside the equilibrium curve f(lambda).
"""

from __future__ import annotations

from pydantic import Field

from pipeline.analysis import paper, tables
from pipeline.analysis.paper import EXPERIMENTS, MODELS
from pipeline.run.sweep import SweepSpec
from pipeline.studies.base import Execution, Plan, StudyDefinition, StudyParams


class PenetrationParams(StudyParams):
    orderings: int = Field(paper.ORDERINGS_PER_CASE, ge=1, description="random orderings per case")
    seed: int = Field(0, ge=0, description="seed of the orderings")
    record_every: int = Field(0, ge=0, description="steps log: every N-th step, 0 none")
    a_max: float = Field(paper.DEFAULT_A_MAX_MPS2, gt=0, description="a_max, m/s^2")


def specs(params: PenetrationParams) -> list[SweepSpec]:
    """The random-ordering cases, the 100 % cases and the 0 % baselines."""
    base = {"record_every": params.record_every, "seed": params.seed, "a_max_mps2": params.a_max}
    common = {"model": list(MODELS), "experiment": list(EXPERIMENTS)}
    kinds = list(paper.EQUIPPED_KINDS)
    return [
        SweepSpec(
            name="penetration",
            base={**base, "placement": "random"},
            grid={**common, "kind": kinds, "share": list(paper.PENETRATION_SHARES)},
            replicates=params.orderings,
        ),
        SweepSpec(
            name="penetration-100",
            base={**base, "placement": "random", "share": 1.0},
            grid={**common, "kind": kinds},
            replicates=1,
        ),
        SweepSpec(name="penetration-0", base={**base, "share": 0.0}, grid=common, replicates=1),
    ]


def plan(execution: Execution, params: PenetrationParams) -> Plan:
    return Plan(execution.sweeps(specs(params)))


def flags(params: PenetrationParams) -> list[str]:
    default = PenetrationParams()
    out = []
    if params.orderings != default.orderings:
        out.append(f"--orderings {params.orderings}")
    if params.seed != default.seed:
        out.append(f"--seed {params.seed}")
    if params.record_every != default.record_every:
        out.append(f"--steps every={params.record_every}")
    if params.a_max != default.a_max:
        out.append(f"--a-max {params.a_max:g}")
    return out


DEFINITION = StudyDefinition(
    name="penetration",
    verb="reproduce penetration",
    params=PenetrationParams,
    plan=plan,
    read=lambda con, _study_id: tables.penetration_table(con),
    views=("penetration", "equilibrium"),
    figures=("acc-portion-free", "acc-portion-red", "throughput-share"),
    report_sections=("table5", "throughput_share", "equilibrium"),
    flags=flags,
    param_flags={
        "orderings": "--orderings",
        "seed": "--seed",
        "record_every": "--steps",
        "a_max": "--a-max",
    },
)
