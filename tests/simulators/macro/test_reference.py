"""The compiled loop against the numpy transcription of the same equations."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from simulators.macro import MacroConfig, integrate, reference

MODELS = ("gipps", "iidm", "helly")


def _agree(config: MacroConfig) -> None:
    tr = integrate(config)
    rho, v, det = reference.run(config)
    np.testing.assert_allclose(tr.rho_final, rho, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.v_final, v, rtol=0, atol=1e-10)
    np.testing.assert_allclose(tr.det_f, det, rtol=0, atol=1e-12)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("literal", [False, True], ids=["default", "paper_literal"])
@pytest.mark.parametrize("experiment", ["red_light", "free_road"])
def test_loop_matches_numpy_over_the_papers_minute(model: str, literal: bool, experiment: str):
    kwargs = {"model": model, "experiment": experiment, "record_every": 0}
    _agree(MacroConfig.paper_literal(**kwargs) if literal else MacroConfig(**kwargs))


def test_loop_matches_numpy_in_every_variant() -> None:
    for model, flux, gap, exponent, convection, leader in itertools.product(
        MODELS,
        ("paper", "supply_limited"),
        ("own", "mean_next"),
        ("one", "delta1"),
        ("upwind", "downwind", "none"),
        ("blocking", "road"),
    ):
        config = MacroConfig(
            model=model,
            flux=flux,
            gap_mode=gap,
            iidm_close_exponent=exponent,
            convection=convection,
            red_light_leader=leader,
            n_links=120,
            red_light_link=80,
            duration_s=8.0,
            record_every=0,
        )
        _agree(config)


def test_loop_matches_numpy_with_a_fixed_inflow() -> None:
    _agree(MacroConfig(experiment="free_road", inflow_vps=0.35, duration_s=20.0, record_every=0))
