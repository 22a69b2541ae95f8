"""The three studies of the authors' North Bethesda network (repaired, fixed-time signals),
declared as parameters of the arterial study, so each is ``acclab reproduce arterial`` with
the flags :func:`command` prints and shares every batch another of them stored:

- ``full``: the paper's default study, 0 % and 25/50/75 % x ACC, CACC with the base links,
  CACC with the extra links, 10 seeds each: 10 + 3 x 3 x 10 = 100 runs;
- ``headline``: CACC (base links) minus ACC at 50 %, those two arms only, seeds 1-40:
  80 runs, of which the 20 of seeds 1-10 are the full study's batches (same configs, same
  batch ids);
- ``auto-links``: the bottleneck finder's links (``cacc_auto``: the approaches of the most
  saturated signal of the 0 % runs) beside the base links at 50 % CACC, 10 seeds: 30 runs,
  the 0 % and base-link runs being the full study's.

``network=repaired`` is the network with its three lane defects fixed (docs/sumo.md); the
routes are the authors'.
"""

from __future__ import annotations

from pipeline.studies.arterial import DEFINITION, ArterialParams

OPTIONS = {"network": "repaired"}
HEADLINE_SHARE = 0.5
HEADLINE_SEEDS = tuple(range(1, 41))  # up to 40 seeds per arm
STUDIES = ("full", "headline", "auto-links")


def params(name: str, scenario: str) -> ArterialParams:
    """The parameters of study ``name`` (one of :data:`STUDIES`) on the scenario directory."""
    values: dict = {"scenario": scenario, "options": dict(OPTIONS)}
    if name == "headline":
        values |= {"shares": (HEADLINE_SHARE,), "arms": ("acc", "cacc_base"),
                   "seeds": HEADLINE_SEEDS}  # fmt: skip
    elif name == "auto-links":
        values |= {"shares": (HEADLINE_SHARE,), "arms": ("none", "cacc_base", "cacc_auto")}
    elif name != "full":
        raise ValueError(f"unknown North Bethesda study {name!r} (known: {', '.join(STUDIES)})")
    return DEFINITION.parse(values)


def command(name: str, scenario: str) -> str:
    """The ``acclab`` command that runs study ``name``."""
    return DEFINITION.command(params(name, scenario))
