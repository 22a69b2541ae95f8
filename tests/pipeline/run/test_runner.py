"""pipeline.run.runner: the step-length guard recorded with every batch."""

from __future__ import annotations

import pytest

from pipeline.run import runner


@pytest.mark.parametrize(
    ("model", "dt_s", "equipped", "warns"),
    [
        ("iidm", 0.05, False, False),
        ("iidm", 0.1, True, False),
        ("IIDM", 0.2, False, True),
        ("idm", 0.5, False, True),
        ("eidm", 1.0, False, True),
        ("gipps", 0.5, False, False),
        ("helly", 1.0, False, False),
        ("gipps", 0.2, True, True),
        ("helly", 0.1000000001, True, False),
    ],
)
def test_step_length_warning(model, dt_s, equipped, warns):
    message = runner.step_length_warning(model, dt_s, equipped)
    assert (message is not None) == warns
    if message:
        assert f"{dt_s:g} s" in message and "0.1 s" in message


def test_step_length_warning_rejects_nonsense():
    for dt_s in (0.0, -0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            runner.step_length_warning("iidm", dt_s, False)


def test_a_toml_table_of_some_sub_fields_merges_with_the_defaults(tmp_path):
    """``[acc]`` with only ``tau_s`` keeps acc's other defaults, as ``--set acc.tau_s`` does."""
    from pipeline.run.runner import build_config
    from simulators.micro.config import MicroConfig

    toml = tmp_path / "acc.toml"
    toml.write_text("[acc]\ntau_s = 0.5\n")
    from_file = build_config("micro", {}, toml)
    default_acc = MicroConfig.model_fields["acc"].default
    assert from_file.acc.tau_s == 0.5
    assert from_file.acc.g_min_m == default_acc.g_min_m  # not "Field required"
    assert from_file == build_config("micro", {"acc.tau_s": 0.5})
    assert from_file != build_config("micro", {})
