"""fundamental.sql: Edie's flow/density/speed cells and the equilibrium curves."""

import pytest

from pipeline.sql.catalog import connect_tables
from simulators.micro.config import MicroConfig


def _equilibrium(rows, model, vtype):
    return [
        r
        for r in rows
        if r["source"] == "equilibrium" and (r["model"], r["vtype"]) == (model, vtype)
    ]


def test_equilibrium_capacity_and_jam(log):
    con = log.connect(log.runs_table([]))
    rows = log.query(con, "fundamental")
    assert {r["source"] for r in rows} == {"equilibrium"}
    # paper section 4: 3600 / theta_e = 1440, 2400 and 3000 veh/h at v_max = 20 m/s
    for vtype, tau_s, g_min_m, capacity in [
        ("ordinary", 2.05, 4.0, 1440.0),
        ("acc", 1.1, 3.0, 2400.0),
        ("cacc", 0.8, 3.0, 3000.0),
    ]:
        curve = _equilibrium(rows, "iidm", vtype)
        assert len(curve) == 102  # 101 grid densities plus the capacity point
        top = max(curve, key=lambda r: r["flow_veh_per_h"])
        assert top["flow_veh_per_h"] == pytest.approx(capacity)
        assert top["density_veh_per_km"] == pytest.approx(1000 / (g_min_m + 5 + 20 * tau_s))
        assert top["speed_m_per_s"] == pytest.approx(20.0)
        jam = max(curve, key=lambda r: r["density_veh_per_km"])
        assert jam["density_veh_per_km"] == pytest.approx(1000 / (g_min_m + 5))
        assert jam["flow_veh_per_h"] == pytest.approx(0.0, abs=1e-9)
        assert jam["speed_m_per_s"] == pytest.approx(0.0, abs=1e-9)
        for r in curve:
            k = r["density_veh_per_km"] / 1000
            v = r["speed_m_per_s"]
            if 0 < v < 19.99:  # congested branch: the gap is g_min + v tau
                assert 1 / k == pytest.approx(g_min_m + 5 + v * tau_s)
        assert curve[0]["speed_m_per_s"] == 20.0  # k = 0: free speed
    # a = 0 at gap g_min + v tau in Gipps, IIDM and Helly alike: one curve for all three
    for vtype in ("ordinary", "acc", "cacc"):
        flows = [
            [r["flow_veh_per_h"] for r in _equilibrium(rows, m, vtype)]
            for m in ("gipps", "iidm", "helly")
        ]
        assert flows[0] == flows[1] == flows[2]


def test_equilibrium_tunables(log):
    con = log.connect(log.runs_table([]))
    rows = log.query(con, "fundamental", eq_points=10, eq_v_max_m_per_s=15.0)
    curve = _equilibrium(rows, "helly", "ordinary")
    assert len(curve) == 12
    assert max(r["flow_veh_per_h"] for r in curve) == pytest.approx(3600 * 15 / (9 + 15 * 2.05))


def test_edie_on_a_uniform_stream(log):
    # vehicles every 50 m at 10 m/s, recorded each 1 s: q = v / s = 0.2 veh/s = 720 veh/h,
    # k = 1 / s = 20 veh/km, v = 10 m/s in every interior cell
    rows = []
    for n in range(40):
        for step in range(61):
            t = float(step)
            rows.append(log.step_row("u1", t, n, x=-1000.0 + 50.0 * n + 10.0 * t, v=10.0))
    runs = log.runs_table([{"run_id": "u1", "dt_s": 1.0, "duration_s": 60.0}])
    con = log.connect(runs, steps=rows)
    cells = [
        r
        for r in log.query(con, "fundamental", fd_window_m=100.0, fd_window_s=10.0)
        if r["source"] == "micro"
    ]
    interior = [r for r in cells if 0 <= r["x_start_m"] < 500 and r["t_start_s"] < 50]
    assert len(interior) == 25
    for r in interior:
        assert r["flow_veh_per_h"] == pytest.approx(720.0)
        assert r["density_veh_per_km"] == pytest.approx(20.0)
        assert r["speed_m_per_s"] == pytest.approx(10.0)
        assert r["x_end_m"] - r["x_start_m"] == 100.0
        assert r["t_end_s"] - r["t_start_s"] == 10.0
        assert r["n_vehicles"] in (2, 3)
    # speed = q / k in every cell, whatever the cell
    for r in cells:
        assert r["speed_m_per_s"] == pytest.approx(
            r["flow_veh_per_h"] / r["density_veh_per_km"] / 3.6
        )


def test_sumo_cells_use_the_odometer(log):
    # SUMO writes x = null and odometer_m: the same uniform stream as above, on one edge,
    # gives the same interior cells (the odometer stands in for x, cells split by edge)
    rows = []
    for n in range(40):
        for step in range(61):
            odo = 50.0 * n + 10.0 * float(step)
            rows.append(
                log.step_row("s1", float(step), n, edge="e1", x=None, odometer_m=odo, v=10.0)
            )
    runs = log.runs_table([{"run_id": "s1", "simulator": "sumo", "dt_s": 1.0, "duration_s": 60.0}])
    con = log.connect(runs, steps=rows)
    cells = [
        r
        for r in log.query(con, "fundamental", fd_window_m=100.0, fd_window_s=10.0)
        if r["source"] == "sumo"
    ]
    interior = [r for r in cells if 1000 <= r["x_start_m"] < 1500 and r["t_start_s"] < 50]
    assert len(interior) == 25 and {r["edge"] for r in cells} == {"e1"}
    for r in interior:
        assert r["flow_veh_per_h"] == pytest.approx(720.0)
        assert r["density_veh_per_km"] == pytest.approx(20.0)


def test_edie_on_macro_links(log):
    # 20 links of 10 m, uniform rho = 0.05 veh/m and f = 0.5 veh/s, every 0.5 s
    links = [
        {"run_id": "m1", "t": 0.5 * s, "link": i, "x": 10.0 * i, "rho": 0.05, "V": 10.0, "f": 0.5}
        for s in range(41)
        for i in range(20)
    ]
    runs = log.runs_table([{"run_id": "m1", "simulator": "macro", "duration_s": 20.0}])
    con = log.connect(runs, links=links)
    cells = [
        r
        for r in log.query(con, "fundamental", fd_window_m=50.0, fd_window_s=10.0)
        if r["source"] == "macro"
    ]
    assert len(cells) == 8  # 4 space windows x 2 time windows
    for r in cells:
        assert r["density_veh_per_km"] == pytest.approx(50.0)
        assert r["flow_veh_per_h"] == pytest.approx(1800.0)
        assert r["speed_m_per_s"] == pytest.approx(10.0)


def test_real_queue_discharge_stays_under_capacity(log, micro_con):
    con = micro_con(MicroConfig(model="iidm", experiment="free_road", n_vehicles=40))
    rows = con.sql(log.sql("fundamental")).to_arrow_table().to_pylist()
    cells = [r for r in rows if r["source"] == "micro"]
    assert cells
    # the standing queue, before the start-up wave reaches it: the jam density
    # 1 / (g_min + l) = 111 veh/km (90 m cells hold exactly 10 fronts 9 m apart)
    con.execute("set variable fd_window_m = 90")
    (queue,) = (
        con.sql(
            "select * from (" + log.sql("fundamental") + ") where source = 'micro'"
            " and x_start_m = -270 and t_start_s = 0"
        )
        .to_arrow_table()
        .to_pylist()
    )
    con.execute("reset variable fd_window_m")
    assert queue["density_veh_per_km"] == pytest.approx(1000 / 9)
    assert queue["flow_veh_per_h"] == pytest.approx(0.0, abs=1.0)
    # every cell's speed is within [0, v_max] and its flow below the discharge's peak
    assert all(0 <= r["speed_m_per_s"] <= 20.0 + 1e-9 for r in cells)
    assert max(r["flow_veh_per_h"] for r in cells) < 2600.0


def test_real_macro_and_micro_on_one_table(log):
    import pyarrow as pa

    from simulators.macro import MacroConfig
    from simulators.macro import simulate as macro_simulate
    from simulators.micro import simulate as micro_simulate

    macro = macro_simulate(MacroConfig(model="iidm", experiment="free_road"))
    micro = micro_simulate(MicroConfig(model="iidm", experiment="free_road", n_vehicles=60))
    con = connect_tables(
        pa.concat_tables([macro.runs, micro.runs]), steps=micro.steps, links=macro.links
    )
    rows = con.sql(log.sql("fundamental")).to_arrow_table().to_pylist()
    assert {r["source"] for r in rows} == {"macro", "micro", "equilibrium"}
    macro_cells = [r for r in rows if r["source"] == "macro"]
    # the macro queue starts at the jam density 1 / (g_min + l); nothing exceeds it or v_max
    assert max(r["density_veh_per_km"] for r in macro_cells) == pytest.approx(1000 / 9)
    assert all(r["speed_m_per_s"] <= 20.0 + 1e-9 for r in macro_cells if r["speed_m_per_s"])
    # just past the signal the macro flow stays below the equilibrium capacity 1440 veh/h,
    # while the micro IIDM queue's discharge pulse exceeds it (about 1460-1520 veh/h)
    at_signal = {
        (r["source"], r["t_start_s"]): r["flow_veh_per_h"]
        for r in rows
        if r["source"] != "equilibrium" and r["x_start_m"] == 0.0
    }
    assert all(at_signal[("macro", t)] < 1440.0 for t in (0.0, 10.0, 20.0, 30.0, 40.0, 50.0))
    assert max(at_signal[("micro", t)] for t in (10.0, 20.0)) > 1440.0
