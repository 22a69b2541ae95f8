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
