"""The simulator's contract: schemas, determinism, batch = separate runs, Table 3."""

import numpy as np
import pyarrow.compute as pc
import pytest

from eventlog.schema import SIM_RUNS_SCHEMA
from simulators.micro import MicroConfig, simulate
from simulators.micro.simulate import EVENTS_SCHEMA, STEPS_SCHEMA

PAPER_TABLE3 = {
    (0.8, "free_road"): (23, 20, 20),
    (0.8, "red_light"): (20, 19, 20),
    (1.5, "free_road"): (26, 23, 22),
    (1.5, "red_light"): (22, 21, 21),
    (2.5, "free_road"): (27, 24, 23),
    (2.5, "red_light"): (22, 22, 22),
}


def test_tables_follow_the_schemas():
    r = simulate(MicroConfig(replicates=2, share=0.5, kind="cacc", n_vehicles=10, duration_s=5))
    assert r.steps.schema.equals(STEPS_SCHEMA)
    assert r.events.schema.equals(EVENTS_SCHEMA)
    assert r.runs.schema.equals(SIM_RUNS_SCHEMA)
    assert r.steps.num_rows == 2 * 10 * 101
    assert r.runs.num_rows == 2
    assert set(r.steps.column("vtype").to_pylist()) <= {"ordinary", "acc", "cacc"}


def test_same_config_same_tables():
    cfg = MicroConfig(replicates=3, share=0.5, seed=5, n_vehicles=20, duration_s=10)
    a, b = simulate(cfg), simulate(cfg)
    assert a.steps.equals(b.steps) and a.events.equals(b.events) and a.runs.equals(b.runs)


def test_batch_equals_separate_single_runs():
    cfg = MicroConfig(model="iidm", kind="cacc", share=0.5, replicates=4, seed=11, n_vehicles=30)
    batch = simulate(cfg)
    for r, pattern in enumerate(batch.runs.column("pattern").to_pylist()):
        single = simulate(
            cfg.model_copy(
                update={"placement": "pattern", "pattern": pattern, "replicates": 1, "share": 0.0}
            )
        )
        run_id = batch.runs.column("run_id")[r].as_py()
        mask = pc.equal(batch.steps.column("run_id"), run_id)
        mine = batch.steps.filter(mask)
        for col in ("x", "v", "a", "gap"):
            np.testing.assert_array_equal(
                mine.column(col).to_numpy(zero_copy_only=False),
                single.steps.column(col).to_numpy(zero_copy_only=False),
            )
        ev_mask = pc.equal(batch.events.column("run_id"), run_id)
        assert batch.events.filter(ev_mask).column("t").equals(single.events.column("t"))


def test_run_ids_are_deterministic_and_distinct():
    a = simulate(MicroConfig(replicates=3, n_vehicles=2, duration_s=1)).runs
    b = simulate(MicroConfig(replicates=3, n_vehicles=2, duration_s=1, seed=1)).runs
    ids_a, ids_b = a.column("run_id").to_pylist(), b.column("run_id").to_pylist()
    assert len(set(ids_a)) == 3 and not set(ids_a) & set(ids_b)


def _count(**kw) -> int:
    ev = simulate(MicroConfig(record_every=0, **kw)).events.to_pydict()
    return sum(1 for k, t in zip(ev["kind"], ev["t"], strict=True) if k == "detector" and t < 60)


def test_table3_matches_the_paper_in_17_of_18_cells():
    ours = {}
    for (a_max, exp), paper in PAPER_TABLE3.items():
        for model, value in zip(("gipps", "iidm", "helly"), paper, strict=True):
            ours[(a_max, exp, model)] = (
                _count(model=model, experiment=exp, a_max_mps2=a_max),
                value,
            )
    mismatches = {k: v for k, v in ours.items() if v[0] != v[1]}
    # the one known difference: Gipps, red light, a_max 1.5 gives 21 (paper 22), as the
    # authors' own code of the time does (pipeline/errata.md)
    assert mismatches == {(1.5, "red_light", "gipps"): (21, 22)}


def test_gipps_red_light_22nd_vehicle_crosses_just_after_60_s():
    ev = simulate(
        MicroConfig(model="gipps", experiment="red_light", duration_s=62, record_every=0)
    ).events.to_pydict()
    ts = sorted(t for k, t in zip(ev["kind"], ev["t"], strict=True) if k == "detector")
    assert 60.0 < ts[21] < 61.0


@pytest.mark.parametrize("placement", ["head", "tail", "interleave", "shuffle", "random"])
def test_runs_record_the_mix(placement):
    runs = simulate(
        MicroConfig(placement=placement, share=0.5, kind="acc", n_vehicles=10, duration_s=1)
    ).runs.to_pylist()[0]
    assert runs["placement"] == placement and runs["share"] == 0.5 and runs["kind"] == "acc"
    assert len(runs["pattern"]) == 10 and set(runs["pattern"]) <= {"O", "A"}


def test_recorded_values_are_quantized_to_the_configured_power_of_two():
    kw = dict(kind="cacc", share=0.5, n_vehicles=20, duration_s=20, seed=2)
    exact = simulate(MicroConfig(record_quantum=None, **kw)).steps
    rounded = simulate(MicroConfig(**kw)).steps
    for col in ("x", "v", "a", "gap"):
        a = exact.column(col).to_numpy(zero_copy_only=False)
        b = rounded.column(col).to_numpy(zero_copy_only=False)
        np.testing.assert_allclose(a, b, rtol=0, atol=2.0**-21)
        finite = b[~np.isnan(b)]
        np.testing.assert_array_equal(finite * 2**20, np.round(finite * 2**20))
    with pytest.raises(ValueError, match="power of two"):
        MicroConfig(record_quantum=0.001)
