"""safety.sql, safety_vehicles.sql and braking.sql on constructed and real step logs."""

import pytest

from simulators.micro.config import MicroConfig


def _closing_pair(log, run_id="r1"):
    # leader 0 at 10 m/s; follower 1 at 15 m/s, 20 m behind, closing at 5 m/s; steps 0.5 s.
    # follower: gap 20, 17.5, 15, 12.5 m -> TTC 4, 3.5, 3, 2.5 s; time gap 1.33, 1.17, 1.0,
    # 0.83 s; a = 0, -1, -2, -3 m/s2 -> jerk -2 m/s3
    rows = []
    for k in range(4):
        t = 0.5 * k
        rows.append(log.step_row(run_id, t, 0, x=100 + 10 * t, v=10.0, a=0.0))
        rows.append(
            log.step_row(
                run_id,
                t,
                1,
                vtype="acc",
                x=75 + 15 * t,
                v=15.0,
                a=-1.0 * k,
                gap=20 - 5 * t,
                leader_id=0,
            )
        )
    return rows


def _runs(log, **extra):
    return log.runs_table([{"run_id": "r1", "dt_s": 0.5, "duration_s": 2.0, **extra}])


def test_vehicle_surrogates_known_answer(log):
    con = log.connect(_runs(log), steps=_closing_pair(log))
    rows = {r["veh_id"]: r for r in log.query(con, "safety_vehicles")}
    follower = rows["1"]
    assert follower["vtype"] == "acc"
    assert follower["min_ttc_s"] == pytest.approx(2.5)
    assert follower["min_time_gap_s"] == pytest.approx(12.5 / 15)
    assert follower["min_gap_m"] == pytest.approx(12.5)
    assert follower["time_with_leader_s"] == pytest.approx(2.0)  # 4 rows x 0.5 s
    assert follower["share_time_gap_below"] == pytest.approx(0.25)  # only 0.83 s < 1 s
    assert follower["share_ttc_below"] == 0.0  # never under 1.5 s
    assert follower["max_decel_m_per_s2"] == pytest.approx(3.0)
    assert follower["max_abs_jerk_m_per_s3"] == pytest.approx(2.0)
    leader = rows["0"]
    assert leader["min_ttc_s"] is None and leader["share_ttc_below"] is None
    assert leader["max_decel_m_per_s2"] == 0.0
    tuned = {r["veh_id"]: r for r in log.query(con, "safety_vehicles", ttc_threshold_s=3.1)}
    assert tuned["1"]["share_ttc_below"] == pytest.approx(0.5)  # 3.0 and 2.5 s
    assert tuned["1"]["time_ttc_below_s"] == pytest.approx(1.0)


def test_a_gap_without_leader_is_a_fixed_obstacle(log):
    # the micro head in front of the blocking vehicle: gap set, leader_id null
    steps = [log.step_row("r1", 0.5 * k, 0, v=10.0, gap=30.0 - 5 * k) for k in range(3)]
    con = log.connect(_runs(log), steps=steps)
    (row,) = log.query(con, "safety_vehicles")
    assert row["min_ttc_s"] == pytest.approx(20.0 / 10.0)
    assert row["min_time_gap_s"] == pytest.approx(2.0)


def test_standing_vehicles_have_no_time_gap(log):
    steps = [log.step_row("r1", 0.5 * k, 1, v=0.0, gap=4.0, leader_id=0) for k in range(3)]
    steps += [log.step_row("r1", 0.5 * k, 0, v=0.0) for k in range(3)]
    con = log.connect(_runs(log), steps=steps)
    row = {r["veh_id"]: r for r in log.query(con, "safety_vehicles")}["1"]
    assert row["min_time_gap_s"] is None and row["min_ttc_s"] is None
    assert row["share_time_gap_below"] == 0.0 and row["share_ttc_below"] == 0.0


def test_per_run_and_type(log):
    con = log.connect(_runs(log, model="helly", kind="acc", share=0.5), steps=_closing_pair(log))
    rows = {r["vtype"]: r for r in log.query(con, "safety")}
    assert set(rows) == {"acc", "ordinary", "all"}
    assert rows["all"]["n_vehicles"] == 2
    assert rows["all"]["min_ttc_s"] == pytest.approx(2.5)
    assert rows["all"]["share_time_gap_below"] == pytest.approx(0.25)
    assert rows["all"]["max_decel_m_per_s2"] == pytest.approx(3.0)
    assert rows["ordinary"]["min_ttc_s"] is None
    assert rows["all"]["model"] == "helly"


def test_braking_per_model_and_experiment(log):
    runs = log.runs_table(
        [
            {"run_id": "r1", "dt_s": 0.5, "model": "helly", "experiment": "red_light"},
            {"run_id": "r2", "dt_s": 0.5, "model": "helly", "experiment": "red_light"},
        ]
    )
    steps = _closing_pair(log, "r1") + [
        log.step_row("r2", 0.5 * k, 0, v=10.0, a=a) for k, a in enumerate([0.0, -2.5, -4.0, -1.0])
    ]
    rows = {r["vtype"]: r for r in log.query(log.connect(runs, steps=steps), "braking")}
    every = rows["all"]
    assert (every["n_runs"], every["n_vehicles"]) == (2, 3)
    assert every["max_decel_m_per_s2"] == pytest.approx(4.0)
    assert (every["max_decel_run_id"], every["max_decel_veh_id"]) == ("r2", "0")
    assert every["max_decel_t_s"] == pytest.approx(1.0)
    assert every["max_abs_jerk_m_per_s3"] == pytest.approx(6.0)  # (-1 - (-4)) / 0.5
    # time over b = 2 m/s2: r1 follower at -3 (one 0.5 s row), r2 at -2.5 and -4
    assert every["time_decel_above_b_s"] == pytest.approx(1.5)
    assert rows["acc"]["max_decel_m_per_s2"] == pytest.approx(3.0)


def test_real_helly_brakes_hardest_at_the_red_light(log, micro_con):
    con = micro_con(
        *[
            MicroConfig(model=m, experiment="red_light", n_vehicles=30)
            for m in ("gipps", "iidm", "helly")
        ]
    )
    rows = con.sql(log.sql("braking")).to_arrow_table().to_pylist()
    decel = {r["model"]: r["max_decel_m_per_s2"] for r in rows if r["vtype"] == "all"}
    # the paper: Helly's braking in front of the red light is "prohibitively sharp"
    assert decel["helly"] > 3.0 > 2.0 > decel["iidm"]
    assert decel["helly"] > 1.5 * decel["gipps"]
    above = {r["model"]: r["time_decel_above_b_s"] for r in rows if r["vtype"] == "all"}
    assert above["helly"] > 1.0 and above["iidm"] == 0.0
    safety = con.sql(log.sql("safety")).to_arrow_table().to_pylist()
    assert {r["model"] for r in safety} == {"gipps", "iidm", "helly"}
    assert all(r["min_gap_m"] > 0 for r in safety if r["min_gap_m"] is not None)
