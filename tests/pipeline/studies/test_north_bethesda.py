"""The North Bethesda study definitions produce the configs and batches they say, without
running SUMO: the full study's 100 runs, the headline's 80 of which seeds 1-10 are the full
study's batches, and the auto-links study's plan (0 % first, the finder, then CACC with the
base links and with the finder's edge list)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from pipeline.run.runner import batch_id_for
from pipeline.studies import arterial, north_bethesda
from pipeline.studies.base import Execution

SHARED = Path(__file__).resolve().parents[4] / "shared" / "data" / "north_bethesda"
pytestmark = pytest.mark.skipif(not SHARED.is_dir(), reason="shared north_bethesda data absent")


def _configs(params):
    return [c for spec in arterial.specs(params) for c in spec.configs()]


def _arm(config) -> str:
    if config.share == 0:
        return "none"
    return "acc" if config.kind == "acc" else f"cacc_{config.platoon_links}"


@pytest.fixture(scope="module")
def full():
    return north_bethesda.params("full", str(SHARED))


def test_full_study_is_the_default_with_100_runs(full):
    default = arterial.DEFINITION.parse(
        {"scenario": str(SHARED), "options": {"network": "repaired"}}
    )
    assert full == default  # the full study is `reproduce arterial --scenario ... --set ...`
    configs = _configs(full)
    assert len(configs) == 100
    cells = Counter((_arm(c), c.share) for c in configs)
    assert cells[("none", 0.0)] == 10
    for share in (0.25, 0.5, 0.75):
        for arm in ("acc", "cacc_base", "cacc_extra"):
            assert cells[(arm, share)] == 10
    assert {c.network for c in configs} == {"repaired"}
    assert {c.seed for c in configs} == set(range(1, 11))
    assert north_bethesda.command("full", str(SHARED)) == (
        f"acclab reproduce arterial --scenario {SHARED.resolve()} --set network=repaired"
    )


def test_headline_reuses_the_full_study_batches(full):
    headline = north_bethesda.params("headline", str(SHARED))
    configs = _configs(headline)
    assert len(configs) == 80
    assert Counter(_arm(c) for c in configs) == {"acc": 40, "cacc_base": 40}
    assert {c.share for c in configs} == {0.5}
    full_ids = {batch_id_for("sumo", c) for c in _configs(full)}
    ids = {c.seed: set() for c in configs}
    for c in configs:
        ids[c.seed].add(batch_id_for("sumo", c))
    shared = set().union(*(ids[s] for s in range(1, 11)))
    assert len(shared) == 20 and shared <= full_ids
    assert not set().union(*(ids[s] for s in range(11, 41))) & full_ids
    command = north_bethesda.command("headline", str(SHARED))
    assert "--share 0.5" in command and "--arms acc,cacc_base" in command
    # a range of seeds is shown as the README writes it; other seeds one flag each
    assert "--seeds 1-40" in command and "--seed " not in command
    odd = arterial.flags(headline.model_copy(update={"seeds": (1, 3, 4)}))
    assert [f for f in odd if f.startswith("--seed")] == ["--seed 1", "--seed 3", "--seed 4"]


class Recording(Execution):
    """Records the sweeps a plan asks for; batch ids are the configs' own."""

    def __init__(self) -> None:
        super().__init__(Path("/nonexistent"))
        self.calls: list[list] = []

    def sweeps(self, specs):
        self.calls.append(list(specs))
        return {batch_id_for("sumo", c): s.name for s in specs for c in s.configs()}


def test_auto_links_runs_the_zero_share_first_then_both_link_sets(full, monkeypatch):
    auto = north_bethesda.params("auto-links", str(SHARED))
    seen = []

    def finder(_data_dir, baseline_batches):
        seen.append(sorted(baseline_batches))
        return ("AP3323_in", "AP3323_in2")  # what the finder would return

    monkeypatch.setattr(arterial, "auto_platoon_links", finder)
    execution = Recording()
    plan = arterial.plan(execution, auto)
    first, rest = execution.calls
    assert [s.name for s in first] == ["arterial-0"]
    assert [s.name for s in rest] == ["arterial-cacc"]  # the 0 % sweep is not asked twice
    assert rest[0].grid["platoon_links"] == ["base", ["AP3323_in", "AP3323_in2"]]
    configs = rest[0].configs()
    assert len(configs) == 20 and {c.share for c in configs} == {0.5}
    assert len(plan.roles) == 30 and plan.detail == {"auto_links": ["AP3323_in", "AP3323_in2"]}
    full_ids = {batch_id_for("sumo", c) for c in _configs(full)}
    base_ids = {batch_id_for("sumo", c) for c in configs if c.platoon_links == "base"}
    assert seen == [sorted(batch_id_for("sumo", c) for c in first[0].configs())]
    assert base_ids <= full_ids and set(seen[0]) <= full_ids
