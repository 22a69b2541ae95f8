"""The compiled kernel and the numpy reference engine give the same runs (to round-off)."""

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest

from simulators.micro import MicroConfig, simulate


@pytest.mark.parametrize("model", ["gipps", "iidm", "helly"])
@pytest.mark.parametrize("experiment", ["free_road", "red_light"])
def test_engines_agree(model, experiment):
    kw = dict(model=model, experiment=experiment, kind="cacc", share=0.5, replicates=6,
              n_vehicles=30, detectors_m=(0.0, 100.0), seed=4)  # fmt: skip
    ref = simulate(MicroConfig(engine="numpy", **kw))
    fast = simulate(MicroConfig(engine="numba", **kw))
    for col in ("x", "v", "a", "gap"):
        a = ref.steps.column(col).to_numpy(zero_copy_only=False)
        b = fast.steps.column(col).to_numpy(zero_copy_only=False)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    assert ref.events.column("veh_id").equals(fast.events.column("veh_id"))
    assert ref.events.column("source").equals(fast.events.column("source"))
    np.testing.assert_allclose(
        ref.events.column("t").to_numpy(zero_copy_only=False),
        fast.events.column("t").to_numpy(zero_copy_only=False),
        atol=1e-9,
    )
    # compared in Arrow (a Python list of 200 000 modes took longer than both runs)
    modes = [pc.fill_null(r.steps.column("cf_mode").cast(pa.string()), "") for r in (ref, fast)]
    modes_equal = pc.sum(pc.equal(*modes)).as_py() / len(modes[0])
    assert modes_equal > 0.99  # ties between branches may break differently at round-off


def test_virtual_leader_option_agrees():
    kw = dict(model="iidm", experiment="free_road", head_leader_gap_m=50.0, n_vehicles=10)
    ref = simulate(MicroConfig(engine="numpy", **kw))
    fast = simulate(MicroConfig(engine="numba", **kw))
    np.testing.assert_allclose(
        ref.steps.column("x").to_numpy(), fast.steps.column("x").to_numpy(), atol=1e-9
    )
