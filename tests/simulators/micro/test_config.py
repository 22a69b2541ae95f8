"""MicroConfig's time grid and counting window: a mismatch is an error, never silent."""

import pytest
from pydantic import ValidationError

from pipeline.errors import one_line
from simulators.micro import MicroConfig, simulate


def message(**kw) -> str:
    with pytest.raises(ValidationError) as info:
        MicroConfig(**kw)
    text = one_line(info.value)
    assert "\n" not in text
    return text


@pytest.mark.parametrize(
    ("duration", "dt"), [(10.02, 0.05), (0.01, 0.05), (60.0, 0.07), (1.0, 0.3)]
)
def test_duration_not_a_multiple_of_dt_is_an_error(duration, dt):
    text = message(duration_s=duration, dt_s=dt)
    assert f"duration_s = {duration:g} s" in text and f"dt_s = {dt:g} s" in text
    assert "1e-06 of a step" in text


@pytest.mark.parametrize(
    ("duration", "dt", "steps"),
    [(0.3, 0.1, 3), (60.0, 0.05, 1200), (0.1, 0.05, 2), (7.0, 0.25, 28)],
)
def test_round_off_multiples_are_accepted(duration, dt, steps):
    # 0.3 / 0.1 = 2.9999999999999996 in floating point: within the tolerance
    assert MicroConfig(duration_s=duration, dt_s=dt).n_steps == steps


def test_explicit_window_longer_than_the_run_is_an_error():
    text = message(duration_s=10.0, count_window_s=60.0)
    assert "count_window_start_s + count_window_s = 0 + 60 = 60 s > duration_s = 10 s" in text
    text = message(duration_s=30.0, count_window_start_s=10.0, count_window_s=30.0)
    assert "10 + 30 = 40 s > duration_s = 30 s" in text
    assert "count_window_start_s = 30 s is not before duration_s = 30 s" in message(
        duration_s=30.0, count_window_start_s=30.0
    )


@pytest.mark.parametrize(
    ("kw", "window"),
    [
        ({}, 60.0),  # the paper's minute
        ({"duration_s": 65.0}, 60.0),  # Table 3 runs 65 s and still counts one minute
        ({"duration_s": 10.0}, 10.0),  # `acclab run micro --duration 10`: the whole run
        ({"duration_s": 100.0, "count_window_start_s": 50.0}, 50.0),
        ({"duration_s": 10.0, "count_window_s": None}, 10.0),  # null = not given
        ({"duration_s": 10.0, "count_window_s": 4.0}, 4.0),  # explicit and inside: kept
        ({"duration_s": 60.0, "count_window_start_s": 0.1, "count_window_s": 59.9}, 59.9),
    ],
)
def test_default_window_follows_a_short_run(kw, window):
    assert MicroConfig(**kw).count_window_s == window


def test_runs_table_records_the_resolved_window():
    runs = simulate(MicroConfig(n_vehicles=2, duration_s=1.0, record_every=0)).runs.to_pylist()
    assert (runs[0]["count_window_start_s"], runs[0]["count_window_s"]) == (0.0, 1.0)
    assert '"count_window_s":1.0' in runs[0]["config_json"]


def test_default_config_digest_is_unchanged_by_the_window_default():
    # an explicit 60 s window and the default one are the same config (stores stay valid)
    assert MicroConfig().digest() == MicroConfig(count_window_s=60.0).digest()
