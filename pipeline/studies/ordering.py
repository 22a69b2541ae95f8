"""Section 4: where the equipped vehicles stand in the queue.

At 25 % and 50 % ACC or CACC: all at the head, all at the tail, interleaved (one run each),
and random orderings (the median of ``orderings``), beside the 0 % baseline. Read: the
vehicles through the first signal by placement, and the paper's two claims (25 % at the head
beats 50 % at the tail; interleaved CACC gains nothing over interleaved ACC).
"""

from __future__ import annotations

from pydantic import Field

from pipeline.analysis import paper, tables
from pipeline.analysis.paper import EXPERIMENTS, MODELS
from pipeline.run.sweep import SweepSpec
from pipeline.studies.base import Execution, Plan, StudyDefinition, StudyParams


class OrderingParams(StudyParams):
    orderings: int = Field(paper.ORDERINGS_PER_CASE, ge=1, description="random orderings per case")
    seed: int = Field(0, ge=0, description="seed of the orderings")


def specs(params: OrderingParams) -> list[SweepSpec]:
    base = {"record_every": 0, "seed": params.seed}
    common = {
        "model": list(MODELS),
        "experiment": list(EXPERIMENTS),
        "kind": list(paper.EQUIPPED_KINDS),
        "share": list(paper.ORDERING_SHARES),
    }
    return [
        SweepSpec(
            name="ordering",
            base=base,
            grid={**common, "placement": ["head", "tail", "interleave"]},
            replicates=1,
        ),
        SweepSpec(
            name="ordering-random",
            base={**base, "placement": "random"},
            grid=common,
            replicates=params.orderings,
        ),
        SweepSpec(
            name="penetration-0",
            base={**base, "share": 0.0, "a_max_mps2": paper.DEFAULT_A_MAX_MPS2},
            grid={"model": list(MODELS), "experiment": list(EXPERIMENTS)},
            replicates=1,
        ),
    ]


def plan(execution: Execution, params: OrderingParams) -> Plan:
    return Plan(execution.sweeps(specs(params)))


def flags(params: OrderingParams) -> list[str]:
    default = OrderingParams()
    out = []
    if params.orderings != default.orderings:
        out.append(f"--orderings {params.orderings}")
    if params.seed != default.seed:
        out.append(f"--seed {params.seed}")
    return out


DEFINITION = StudyDefinition(
    name="ordering",
    verb="reproduce ordering",
    params=OrderingParams,
    plan=plan,
    read=lambda con, _study_id: tables.ordering_table(con),
    views=("penetration",),
    flags=flags,
    param_flags={"orderings": "--orderings", "seed": "--seed"},
)
