"""Section 3: the macroscopic model beside the micro model, red light ahead.

IIDM, Gipps and Helly at a_max 0.8, 1.5 and 2.5 m/s^2: the macro model with acclab's
defaults (``default``) and with the equations exactly as printed (``paper_literal``), beside
the 9 red-light micro runs of Table 3. Each batch's role names its variant (``default/iidm/
1.5``), which the table and the contour figure read.
"""

from __future__ import annotations

from typing import Any

from pipeline.analysis import tables
from pipeline.analysis.paper import A_MAX_VALUES, MODELS
from pipeline.studies import table3
from pipeline.studies.base import Execution, Plan, StudyDefinition, StudyParams

RECORD_EVERY = 20  # every 20th step of the links log: the contour figure's resolution


class MacroParams(StudyParams):
    """The macro comparison has no parameters: the paper fixes every one."""


def configs() -> list[tuple[str, dict[str, Any]]]:
    """(role, macro config overrides) of every macro run of the comparison."""
    from pipeline.run.engines import paper_literal

    literal = paper_literal()
    out = []
    for a_max in A_MAX_VALUES:
        for model in MODELS:
            base = {"model": model, "a_max_mps2": a_max, "experiment": "red_light"}
            out.append((f"default/{model}/{a_max}", {**base, "record_every": RECORD_EVERY}))
            out.append(
                (
                    f"paper_literal/{model}/{a_max}",
                    {**base, **literal, "record_every": RECORD_EVERY},
                )
            )
    return out


def micro_configs() -> list[tuple[str, dict[str, Any]]]:
    """Table 3's red-light cells, role ``micro/model/a_max``."""
    return [
        (f"micro/{o['model']}/{o['a_max_mps2']}", o)
        for _, o in table3.configs()
        if o["experiment"] == "red_light"
    ]


def plan(execution: Execution, _params: MacroParams) -> Plan:
    macro, micro = configs(), micro_configs()
    total = len(macro) + len(micro)
    roles = execution.configs("macro", macro, total=total)
    roles.update(execution.configs("micro", micro, total=total))
    return Plan(roles)


DEFINITION = StudyDefinition(
    name="macro",
    verb="reproduce macro",
    params=MacroParams,
    plan=plan,
    read=tables.macro_table,
    views=("throughput", "macro_throughput", "macro_contours"),
    figures=("macro-contours",),
    report_sections=("table4",),
)
