"""Physics of the micro simulator: facts that fail if the model or the update is wrong."""

import numpy as np
import polars as pl
import pytest
from pydantic import ValidationError

from simulators.micro import MicroConfig, models, simulate

MODELS = ["gipps", "iidm", "helly"]


def steps(**kw) -> pl.DataFrame:
    # exact recording: these tests compare values to closed forms
    return pl.from_arrow(simulate(MicroConfig(record_quantum=None, **kw)).steps)


def crossings(source: str = "x0", **kw) -> pl.DataFrame:
    events = pl.from_arrow(simulate(MicroConfig(record_every=0, **kw)).events)
    return events.filter((pl.col("kind") == "detector") & (pl.col("source") == source)).sort("t")


@pytest.mark.parametrize("model", MODELS)
def test_platoon_at_equilibrium_keeps_headway_2_5_s(model):
    # every vehicle at v_max with the equilibrium gap: nobody accelerates, headway 2.5 s
    s = steps(
        model=model, experiment="free_road", initial_speed_mps=20.0, n_vehicles=10, duration_s=20.0
    )
    assert s["a"].abs().max() < 1e-9
    e = crossings(
        model=model,
        experiment="free_road",
        initial_speed_mps=20.0,
        n_vehicles=10,
        duration_s=30.0,
        detectors_m=(10.0,),
        source="x10",
    )
    np.testing.assert_allclose(e["t"].diff().drop_nulls().to_numpy(), 2.5, atol=1e-9)


@pytest.mark.parametrize("model", MODELS)
def test_long_platoon_settles_at_equilibrium_headway(model):
    # starting at 10 m/s the platoon accelerates; far downstream it flows at 1440 veh/h
    e = crossings(
        model=model,
        experiment="free_road",
        initial_speed_mps=10.0,
        n_vehicles=30,
        duration_s=300.0,
        detectors_m=(0.0, 4000.0),
        source="x4000",
    )
    last = e["t"].diff().to_numpy()[-5:]
    np.testing.assert_allclose(last, 2.5, atol=1e-3)
    np.testing.assert_allclose(3600.0 / last, 1440.0, rtol=1e-3)


@pytest.mark.parametrize("model", ["gipps", "helly"])
def test_head_accelerates_at_exactly_a_max_until_v_max(model):
    head = (
        steps(model=model, experiment="free_road", n_vehicles=2, duration_s=20.0)
        .filter(pl.col("veh_id") == 0)
        .sort("t")
    )
    below = head.filter(pl.col("v") < 20.0 - 1.5 * 0.05)
    assert len(below) > 200
    assert (below["a"] == 1.5).all()
    assert head["v"].max() == pytest.approx(20.0)
    assert (head.filter(pl.col("t") > 14.0)["a"] == 0.0).all()


def test_iidm_head_approaches_v_max_asymptotically():
    head = (
        steps(model="iidm", experiment="free_road", n_vehicles=2, duration_s=60.0)
        .filter(pl.col("veh_id") == 0)
        .sort("t")
    )
    v, a = head["v"].to_numpy(), head["a"].to_numpy()
    assert (v < 20.0).all() and v[-1] > 19.5
    assert (np.diff(v) > 0).all()
    # the applied acceleration is a* of the speed at the start of each step
    np.testing.assert_allclose(a, 1.5 * (1 - (v / 20.0) ** 4), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("experiment", ["free_road", "red_light"])
def test_no_overlap_no_backwards(model, experiment):
    s = steps(
        model=model,
        experiment=experiment,
        n_vehicles=40,
        kind="cacc",
        share=0.5,
        replicates=3,
        seed=1,
        duration_s=90.0,
    )
    min_gap = s.filter(pl.col("gap").is_not_null())["gap"].min()
    # Helly's abrupt braking dips below g_min (the paper's complaint) but never overlaps
    assert min_gap > (0.5 if model == "helly" else 2.9)
    assert s["v"].min() >= 0.0
    dx = (
        s.sort("run_id", "veh_id", "t")
        .group_by("run_id", "veh_id")
        .agg(pl.col("x").diff().min().alias("dx"))
    )
    assert dx["dx"].min() >= 0.0


@pytest.mark.parametrize("model", MODELS)
def test_red_light_head_stops_at_second_signal_with_g_min(model):
    head = (
        steps(model=model, experiment="red_light", n_vehicles=5, duration_s=120.0)
        .filter(pl.col("veh_id") == 0)
        .sort("t")
    )
    last = head.row(-1, named=True)
    assert last["x"] == pytest.approx(300.0, abs=1e-6)
    assert last["gap"] == pytest.approx(4.0, abs=1e-6)
    assert last["v"] == pytest.approx(0.0, abs=1e-6)


def test_standing_vehicles_do_not_creep_but_the_head_starts():
    s = steps(model="iidm", experiment="red_light", n_vehicles=3, duration_s=0.1)
    first = s.filter(pl.col("t") == 0.0).sort("veh_id")
    assert first["a"].to_list()[0] == pytest.approx(1.5)  # blocking vehicle 304 m ahead
    assert first["a"].to_list()[1:] == [0.0, 0.0]
    assert first["cf_mode"].to_list()[1:] == ["stand", "stand"]


def test_cacc_behind_cacc_uses_cacc_model_and_behind_ordinary_acc_parameters():
    # queue O C C from 10 m/s: the ordinary head accelerates, the others react; check the
    # accelerations at t = 1 s against the model functions evaluated by hand
    s = steps(
        model="gipps",
        experiment="free_road",
        placement="pattern",
        pattern="OCC",
        n_vehicles=3,
        initial_speed_mps=10.0,
        duration_s=2.0,
    ).sort("t", "veh_id")
    assert s.filter(pl.col("t") == 0.0)["gap"].to_list()[1:] == pytest.approx([14.0, 11.0])
    now = s.filter((pl.col("t") - 1.0).abs() < 1e-9)
    before = s.filter((pl.col("t") - 0.95).abs() < 1e-9)
    v, a, gap = (now[c].to_numpy() for c in ("v", "a", "gap"))
    # vehicle 1: CACC behind ordinary -> base model (Gipps) with ACC tau 1.1, g_min 3
    exp1, _ = models.gipps(
        v[1:2], v[0:1], gap[1:2], a_max=1.5, v_max=20.0, b=2.0, tau=1.1, g_min=3.0, dt=0.05
    )
    assert a[1] == pytest.approx(exp1[0], abs=1e-12)
    # vehicle 2: CACC behind CACC -> IIDM with tau 0.8, g_min 3, blended with CAH, using
    # the leader's acceleration of the previous step
    a_iidm, _ = models.iidm(
        v[2:3],
        v[1:2],
        gap[2:3],
        a_max=1.5,
        v_max=20.0,
        b=2.0,
        tau=0.8,
        g_min=3.0,
        delta1=8,
        delta2=4,
    )
    a_cah = models.cah(v[2:3], v[1:2], gap[2:3], before["a"].to_numpy()[1:2], a_max=1.5)
    exp2, _ = models.cacc_blend(a_iidm, a_cah, b=2.0, coolness=1.0)
    assert a[2] == pytest.approx(exp2[0], abs=1e-12)
    gipps2, _ = models.gipps(
        v[2:3], v[1:2], gap[2:3], a_max=1.5, v_max=20.0, b=2.0, tau=1.1, g_min=3.0, dt=0.05
    )
    assert abs(exp2[0] - gipps2[0]) > 1e-3  # the two readings are distinguishable here


def test_cacc_platoon_flows_faster_than_acc_and_ordinary():
    def count(pattern):
        e = crossings(model="iidm", experiment="free_road", placement="pattern", pattern=pattern)
        return int((e["t"] < 60.0).sum())

    assert count("O") < count("A") < count("C")


def test_detector_crossing_time_is_exact_for_constant_acceleration():
    # Gipps head from standstill at a_max: crosses 50 m at sqrt(2 * 50 / 1.5)
    e = crossings(
        model="gipps", experiment="free_road", n_vehicles=1, detectors_m=(0.0, 50.0), source="x50"
    )
    assert e["t"][0] == pytest.approx(np.sqrt(100 / 1.5), abs=1e-9)
    assert e["v"][0] == pytest.approx(1.5 * np.sqrt(100 / 1.5), abs=1e-9)


@pytest.mark.parametrize(
    "kw",
    [
        {"model": "idm"},
        {"experiment": "green"},
        {"a_max_mps2": -1.0},
        {"dt_s": 0.0},
        {"n_vehicles": 0},
        {"detectors_m": (400.0,)},  # beyond the second signal
        {"unknown_field": 1},
    ],
)
def test_bad_config_is_rejected(kw):
    with pytest.raises(ValidationError):
        MicroConfig(**kw)
