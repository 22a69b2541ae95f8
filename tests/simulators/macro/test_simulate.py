"""simulate(): the event-log tables of a macro run, the detector events, determinism."""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pytest

from eventlog.identity import run_id_for
from eventlog.schema import LINKS_SCHEMA, SIM_RUNS_SCHEMA, events_schema, steps_schema
from simulators.macro import MacroConfig, detector_crossings, integrate, simulate
from simulators.macro.kernel import Trajectory


@pytest.fixture(scope="module")
def default_run():
    config = MacroConfig(replicates=2)
    return config, simulate(config)


def test_tables_follow_the_schemas(default_run) -> None:
    _, result = default_run
    assert result.runs.schema.equals(SIM_RUNS_SCHEMA)
    assert result.steps.schema.equals(steps_schema())
    assert result.steps.num_rows == 0
    assert result.events.schema.equals(events_schema())
    assert result.links.schema.equals(LINKS_SCHEMA)
    assert set(result.tables()) == {"runs", "steps", "events", "links"}


def test_runs_rows(default_run) -> None:
    config, result = default_run
    rows = result.runs.to_pylist()
    assert [r["run_id"] for r in rows] == [
        run_id_for("macro", config.identity_digest(), r) for r in (0, 1)
    ]
    row = rows[0]
    assert row["simulator"] == "macro"
    assert (row["experiment"], row["model"], row["a_max"]) == ("red_light", "iidm", 1.5)
    assert (row["kind"], row["share"], row["placement"], row["pattern"]) == (None, 0.0, None, None)
    assert (row["dt_s"], row["duration_s"]) == (0.05, 60.0)
    assert (row["count_window_start_s"], row["count_window_s"]) == (0.0, 60.0)
    assert row["config_json"] == config.canonical_json()
    assert [r["replicate"] for r in rows] == [0, 1]


def test_links_rows(default_run) -> None:
    config, result = default_run
    links = result.links
    n_rec = config.n_steps // config.record_every + 1
    assert links.num_rows == 2 * n_rec * config.n_links
    first = links.slice(0, config.n_links).to_pydict()
    assert first["t"] == [0.0] * config.n_links
    assert first["link"] == list(range(1, 241))
    assert first["x"][49] == 0.0 and first["x"][0] == -245.0 and first["x"][109] == 300.0
    # the paper's initial state: jam in links 1..49, empty from link 50, speeds 0
    assert first["rho"][:49] == [1 / 9] * 49 and first["rho"][49:] == [0.0] * 191
    assert set(first["V"]) == {0.0} and set(first["f"]) == {0.0}
    t = np.asarray(links["t"])
    assert t[-1] == pytest.approx(60.0)
    # the red-light link never lets a vehicle out
    red = links.filter(pa.compute.equal(links["link"], 110))
    assert max(red["f"].to_pylist()) == 0.0


def test_replicates_repeat_the_same_run(default_run) -> None:
    _, result = default_run
    ev = result.events
    ids = ev["run_id"].unique().to_pylist()
    a = ev.filter(pa.compute.equal(ev["run_id"], ids[0])).drop(["run_id"])
    b = ev.filter(pa.compute.equal(ev["run_id"], ids[1])).drop(["run_id"])
    assert a.equals(b)


def test_same_config_same_tables() -> None:
    config = MacroConfig(model="gipps", a_max_mps2=2.5)
    one, two = simulate(config), simulate(config)
    for name, table in one.tables().items():
        assert table.equals(two.tables()[name]), name


def test_detector_events_count_the_cumulative_flow(default_run) -> None:
    config, result = default_run
    ev = result.events.filter(pa.compute.equal(result.events["run_id"], result.runs["run_id"][0]))
    signals = ev.filter(pa.compute.equal(ev["kind"], "signal")).to_pylist()
    assert [(s["source"], s["detail"], s["t"]) for s in signals] == [
        ("signal_1", "green", 0.0),
        ("signal_2", "red", 0.0),
    ]
    det = ev.filter(pa.compute.equal(ev["kind"], "detector")).to_pydict()
    assert set(det["source"]) == {"x0"} and set(det["vtype"]) == {"ordinary"}
    assert det["veh_id"] == list(range(len(det["veh_id"])))  # 0 = the head, as micro
    assert np.all(np.diff(det["t"]) > 0)
    assert det["t"][0] == 0.05  # the head's front moves in the first step with speed
    total = integrate(config).det_f.sum() * config.dt_s
    # "front": vehicle j passes at N = j, so floor(N(60)) + 1 vehicles
    assert len(det["t"]) == math.floor(total) + 1
    assert all(v > 0 for v in det["v"]) and all(g >= 4.0 - 1e-9 for g in det["gap"])


def test_rear_convention_counts_one_fewer() -> None:
    front = simulate(MacroConfig(model="gipps")).events
    rear = simulate(MacroConfig(model="gipps", detector_convention="rear")).events
    n_front = pa.compute.sum(pa.compute.equal(front["kind"], "detector")).as_py()
    n_rear = pa.compute.sum(pa.compute.equal(rear["kind"], "detector")).as_py()
    assert n_front == n_rear + 1


def test_crossing_times_are_interpolated_inside_the_step() -> None:
    # a constant flux of 0.4 veh/s: N(t) = 0.4 t, so vehicle j passes at t = 2.5 j
    config = MacroConfig(duration_s=9.0)
    n = config.n_steps
    flux = np.full(n, 0.4)
    empty = np.zeros((0, config.n_links))
    tr = Trajectory(
        t_rec_s=np.zeros(0), rho_rec=empty, v_rec=empty, f_rec=empty,
        det_f=flux, det_v=np.full(n, 5.0), det_rho=np.full(n, 0.08),
        rho_initial=np.zeros(1), rho_final=np.zeros(1), v_final=np.zeros(1),
        inflow_veh=0.0, outflow_veh=0.0, rho_max=0.0, rho_min=0.0,
    )  # fmt: skip
    t, _ = detector_crossings(config, tr)
    np.testing.assert_allclose(t, [0.0, 2.5, 5.0, 7.5], atol=1e-9)
    t, _ = detector_crossings(config.model_copy(update={"detector_convention": "rear"}), tr)
    np.testing.assert_allclose(t, [2.5, 5.0, 7.5], atol=1e-9)


def test_free_road_has_one_signal_event_and_no_links_log_when_asked() -> None:
    result = simulate(MacroConfig(experiment="free_road", record_every=0))
    assert result.links.num_rows == 0 and result.links.schema.equals(LINKS_SCHEMA)
    kinds = result.events["kind"].to_pylist()
    assert kinds.count("signal") == 1


@pytest.mark.parametrize(
    ("model", "expected"),
    [("gipps", (20, 22, 23)), ("iidm", (16, 19, 21)), ("helly", (16, 17, 18))],
)
def test_red_light_throughput_regression_pins(model: str, expected: tuple) -> None:
    """Regression pins, not an independent expectation: the counts this code gave when
    docs/macro.md's table was written (default variant, red light, a_max 0.8 / 1.5 / 2.5).
    A change means that table must be re-measured. The equations themselves are checked by
    hand in test_kernel.py (one step from a hand-made state, per model, and the
    supply-limited flux); the macro_throughput SQL against the flux integral in test_sql.py."""
    got = []
    for a_max in (0.8, 1.5, 2.5):
        ev = simulate(MacroConfig(model=model, a_max_mps2=a_max, record_every=0)).events
        t = np.asarray(ev.filter(pa.compute.equal(ev["kind"], "detector"))["t"])
        got.append(int((t < 60.0).sum()))
    assert tuple(got) == expected
