"""Recordings read back with RrdReader equal the Arrow tables they came from."""

from __future__ import annotations

import json
from pathlib import Path

import duckdb
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest
from rerun.chunk import RrdReader

from eventlog.schema import LINKS_SCHEMA, RUNS_SCHEMA, events_schema, steps_schema
from pipeline.outputs import viewer


def _runs(rows: list[dict]) -> pa.Table:
    full = []
    for r in rows:
        base = {f.name: None for f in RUNS_SCHEMA}
        base.update(batch_id="b1", created_at="2026-12-12T00:00:00Z", code_version="test")
        base.update(r)
        full.append(base)
    return pa.Table.from_pylist(full, schema=RUNS_SCHEMA)


def micro_tables(run_id: str, n_veh: int = 3, n_t: int = 41, dt_s: float = 0.05):
    """A queue of n_veh vehicles accelerating at 1.5 m/s² one after another."""
    rows, events = [], []
    for veh in range(n_veh):
        for k in range(n_t):
            t = k * dt_s
            delay = veh * 0.5
            a = 1.5 if t >= delay else 0.0
            v = 1.5 * max(t - delay, 0.0)
            x = -9.0 * veh + 0.75 * max(t - delay, 0.0) ** 2
            rows.append(
                dict(
                    run_id=run_id,
                    t=t,
                    veh_id=veh,
                    vtype=["ordinary", "acc", "cacc"][veh % 3],
                    edge="main",
                    lane="main",
                    x=x,
                    v=v,
                    a=a,
                    gap=None if veh == 0 else 4.0 + 0.1 * k,
                    leader_id=None if veh == 0 else veh - 1,
                    cf_mode="free",
                    platoon_id=None,
                    platoon_role=None,
                )
            )
        events.append(
            dict(
                run_id=run_id,
                t=0.1 + veh,
                kind="detector",
                source="x0",
                veh_id=veh,
                vtype="ordinary",
                v=1.0 + veh,
                gap=None if veh == 0 else 5.0 + veh,
                detail=None,
            )
        )
    steps = pa.Table.from_pylist(rows, schema=steps_schema())
    ev = pa.Table.from_pylist(events, schema=events_schema())
    return steps, ev


def _con(runs: pa.Table, steps: pa.Table, events: pa.Table, links: pa.Table | None = None):
    con = duckdb.connect()
    con.register("runs", runs)
    con.register("steps", steps)
    con.register("events", events)
    con.register("links", links if links is not None else LINKS_SCHEMA.empty_table())
    return con


def _chunks(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    for chunk in RrdReader(path).stream():
        out.setdefault(chunk.entity_path, []).append(chunk)
    return out


def _column(chunks: list, name: str) -> tuple[np.ndarray, list]:
    """(sim_time s, values) concatenated over the chunks of one entity, sorted by time."""
    times, values = [], []
    for c in chunks:
        rb = c.to_record_batch()
        if name not in rb.schema.names:
            continue
        if "sim_time" in rb.schema.names:
            times += [d.total_seconds() for d in rb.column("sim_time").to_pylist()]
        values += rb.column(name).to_pylist()
    order = np.argsort(times, kind="stable") if times else np.arange(len(values))
    return np.asarray(times)[order] if times else np.asarray([]), [values[i] for i in order]


def _verify(path: Path) -> None:
    """``rerun rrd verify``: the file (recording and blueprint) loads in rerun."""
    import shutil
    import subprocess

    exe = shutil.which("rerun")
    if exe is None:
        return
    proc = subprocess.run(
        [exe, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stderr[-2000:]


def _tensor(cell: list) -> np.ndarray:
    data = cell[0]
    return np.asarray(data["buffer"], dtype=np.float64).reshape(data["shape"])


def test_micro_recording_round_trip(tmp_path: Path) -> None:
    steps, ev = micro_tables("m1")
    runs = _runs(
        [
            dict(
                run_id="m1",
                simulator="micro",
                experiment="free_road",
                model="gipps",
                a_max=1.5,
                config_json="{}",
            )
        ]
    )
    con = _con(runs, steps, ev)
    rec = viewer.record_runs(con, ["m1"], tmp_path / "m1.rrd")
    assert rec.path.is_file() and not rec.spawned
    chunks = _chunks(rec.path)
    for veh in range(3):
        for comp in ("x", "v", "a"):
            path = f"/run/m1/veh/{veh}/{comp}"
            assert path in chunks
            t_s, vals = _column(chunks[path], "Scalars:scalars")
            ref = steps.filter(pc.equal(steps["veh_id"], veh)).sort_by("t")
            np.testing.assert_allclose(t_s, ref["t"].to_numpy(), atol=1e-9)
            assert [v[0] for v in vals] == ref[comp].to_pylist()
        strip_chunks = chunks[f"/run/m1/time_space/veh/{veh}"]
        assert all(c.is_static for c in strip_chunks)
        _, strips = _column(strip_chunks, "LineStrips2D:strips")
        pts = np.asarray(strips[-1][0])
        np.testing.assert_allclose(pts[:, 0], ref["t"].to_numpy(), rtol=1e-6)
        np.testing.assert_allclose(pts[:, 1], ref["x"].to_numpy(), rtol=1e-6, atol=1e-5)
    t_now, now = _column(chunks["/run/m1/time_space/now"], "Points2D:positions")
    np.testing.assert_allclose(t_now, np.arange(41) * 0.05, atol=1e-9)
    at_k = steps.filter(pc.equal(steps["t"], steps["t"][7])).sort_by("veh_id")
    np.testing.assert_allclose(np.asarray(now[7])[:, 1], at_k["x"].to_numpy(), rtol=1e-6, atol=1e-5)
    t_s, vals = _column(chunks["/run/m1/detector/x0/v"], "Scalars:scalars")
    np.testing.assert_allclose(t_s, [0.1, 1.1, 2.1])
    assert [v[0] for v in vals] == [1.0, 2.0, 3.0]
    _, gaps = _column(chunks["/run/m1/detector/x0/gap"], "Scalars:scalars")
    assert [v[0] for v in gaps] == [6.0, 7.0]  # the head has no leader: no gap
    _, marks = _column(chunks["/run/m1/time_space/detector/x0"], "Points2D:positions")
    np.testing.assert_allclose(
        np.asarray(marks[-1]), [[0.1, 0.0], [1.1, 0.0], [2.1, 0.0]], rtol=1e-6
    )
    _, signal = _column(chunks["/run/m1/time_space/signal"], "LineStrips2D:strips")
    assert [pt[1] for pt in signal[-1][0]] == [0.0, 0.0]
    assert "/run/m1/info" in chunks
    assert RrdReader(rec.path).blueprints(), "the blueprint is stored in the file"
    _verify(rec.path)


def test_red_light_signal_from_config() -> None:
    row = {"experiment": "red_light", "config_json": '{"signal_distance_m": 300.0}'}
    assert viewer.signal_positions_m(row) == [0.0, 300.0]
    assert viewer.signal_positions_m({"experiment": "free_road"}) == [0.0]


def test_two_runs_side_by_side(tmp_path: Path) -> None:
    s1, e1 = micro_tables("a", n_veh=2)
    s2, e2 = micro_tables("b", n_veh=2, n_t=21)
    runs = _runs([dict(run_id=r, simulator="micro", config_json="{}") for r in ("a", "b")])
    con = _con(runs, pa.concat_tables([s1, s2]), pa.concat_tables([e1, e2]))
    rec = viewer.record_runs(con, ["a", "b"], tmp_path / "ab.rrd")
    chunks = _chunks(rec.path)
    for run, n_t in (("a", 41), ("b", 21)):
        t_s, _ = _column(chunks[f"/run/{run}/veh/1/v"], "Scalars:scalars")
        np.testing.assert_allclose(t_s, np.arange(n_t) * 0.05, atol=1e-9)  # same clock


def test_missing_run_is_a_clear_error(tmp_path: Path) -> None:
    steps, ev = micro_tables("m1")
    con = _con(_runs([dict(run_id="m1", simulator="micro", config_json="{}")]), steps, ev)
    with pytest.raises(viewer.ViewerDataError, match="nope"):
        viewer.record_runs(con, ["m1", "nope"], tmp_path / "x.rrd")


def test_macro_recording_round_trip(tmp_path: Path) -> None:
    rows = []
    for k in range(4):
        for link in range(5):
            rows.append(
                dict(
                    run_id="M",
                    t=0.05 * k,
                    link=link,
                    x=5.0 * link,
                    rho=0.1 * link + k,
                    V=float(link * k),
                    f=0.01 * (link + k),
                )
            )
    links = pa.Table.from_pylist(rows, schema=LINKS_SCHEMA)
    runs = _runs([dict(run_id="M", simulator="macro", config_json="{}")])
    steps, ev = micro_tables("zz", n_veh=1, n_t=1)
    con = _con(runs, steps, ev, links)
    rec = viewer.record_runs(con, ["M"], tmp_path / "M.rrd")
    chunks = _chunks(rec.path)
    for q in ("rho", "V", "f"):
        _, tensors = _column(chunks[f"/run/M/macro/{q}"], "Tensor:data")
        arr = _tensor(tensors[-1])
        expected = np.array([[r[q] for r in rows if r["link"] == i] for i in range(5)])
        np.testing.assert_array_equal(arr, expected)
        assert f"/run/M/macro/{q}/image" in chunks


NET_XML = """<?xml version="1.0" encoding="UTF-8"?>
<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50">
  <location netOffset="0.00,0.00" convBoundary="0.00,0.00,200.00,0.00"
   origBoundary="0,0,200,0" projParameter="!"/>
  <edge id="e1" from="A" to="B" priority="1">
    <lane id="e1_0" index="0" speed="13.89" length="100.00" shape="0.00,-1.60 100.00,-1.60"/>
  </edge>
  <edge id="e2" from="B" to="C" priority="1">
    <lane id="e2_0" index="0" speed="13.89" length="100.00" shape="100.00,-1.60 200.00,-1.60"/>
  </edge>
  <junction id="A" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0,0"/>
  <junction id="B" type="priority" x="100.00" y="0.00" incLanes="e1_0" intLanes=""
   shape="100,0"/>
  <junction id="C" type="dead_end" x="200.00" y="0.00" incLanes="e2_0" intLanes=""
   shape="200,0"/>
  <connection from="e1" to="e2" fromLane="0" toLane="0" dir="s" state="M"/>
</net>
"""


def test_sumo_recording(tmp_path: Path) -> None:
    (tmp_path / "tiny.net.xml").write_text(NET_XML)
    rows = []
    for k in range(8):  # two vehicles, 1 s steps, 20 m/s from x = 20 m along the route
        for vid, vt, role in ((0, "ordinary", None), (1, "cacc", "follower")):
            x = 20.0 + 20.0 * k - (10.0 if vid == 1 else 0.0)
            rows.append(
                dict(
                    run_id="S",
                    t=float(k),
                    veh_id=vid,
                    vtype=vt,
                    edge="e1" if x < 100 else "e2",
                    lane="e1_0" if x < 100 else "e2_0",
                    x=None,  # SUMO has no corridor coordinate: the odometer places it
                    odometer_m=x,
                    v=20.0,
                    a=0.0,
                    gap=None,
                    leader_id=None,
                    cf_mode=None,
                    platoon_id=None,
                    platoon_role=role,
                )
            )
    steps = pa.Table.from_pylist(rows, schema=steps_schema())
    cfg = json.dumps({"scenario": {"net_file": str(tmp_path / "tiny.net.xml")}})
    runs = _runs([dict(run_id="S", simulator="sumo", config_json=cfg)])
    con = _con(runs, steps, events_schema().empty_table())
    rec = viewer.record_runs(con, ["S"], tmp_path / "S.rrd")
    chunks = _chunks(rec.path)
    _, strips = _column(chunks["/run/S/map/lanes"], "LineStrips2D:strips")
    assert len(strips[-1]) == 2
    t_s, pos = _column(chunks["/run/S/map/vehicles"], "Points2D:positions")
    np.testing.assert_allclose(t_s, np.arange(8.0))
    # v0 moves from x = 20 along the straight road of y = -1.6
    np.testing.assert_allclose(
        [p[0] for p in pos], [[20.0 + 20 * k, -1.6] for k in range(8)], atol=1e-4
    )
    _, colors = _column(chunks["/run/S/map/vehicles"], "Points2D:colors")
    white = 0xFFFFFFFF
    assert colors[0][1] == white  # the CACC follower
    _verify(rec.path)


def test_sumo_colors() -> None:
    assert viewer.sumo_color("ordinary", None) == (40, 110, 255)
    assert viewer.sumo_color("acc", None) == (0, 200, 0)
    assert viewer.sumo_color("cacc", "leader") == (0, 255, 255)
    assert viewer.sumo_color("cacc", "follower") == (255, 255, 255)


def test_recording_of_stored_runs_equals_their_parquet(tmp_path: Path) -> None:
    """Micro and macro runs through the real store and catalog, side by side."""
    import pyarrow.parquet as pq

    from pipeline.run.runner import build_config, ensure_batch
    from pipeline.sql.catalog import open_catalog

    micro = ensure_batch(
        tmp_path, "micro", build_config("micro", dict(n_vehicles=4, duration_s=8.0))
    )
    macro = ensure_batch(
        tmp_path,
        "macro",
        build_config("macro", dict(n_links=60, signal_link=20, red_light_link=40, duration_s=4.0)),
    )
    con = open_catalog(tmp_path)
    (m_id,), (M_id,) = micro.run_ids, macro.run_ids
    rec = viewer.record_runs(con, [m_id, M_id], tmp_path / "both.rrd")
    chunks = _chunks(rec.path)
    steps = pq.read_table(micro.path / "steps.parquet")
    for veh in range(4):
        ref = steps.filter(pc.equal(steps["veh_id"], veh)).sort_by("t")
        for comp in ("v", "a"):
            t_s, vals = _column(chunks[f"/run/{m_id}/veh/{veh}/{comp}"], "Scalars:scalars")
            np.testing.assert_allclose(t_s, ref["t"].to_numpy(), atol=1e-9)
            assert [v[0] for v in vals] == ref[comp].to_pylist()
    links = pq.read_table(macro.path / "links.parquet").sort_by(
        [("link", "ascending"), ("t", "ascending")]
    )
    n_t = len(set(links["t"].to_pylist()))
    _, tensors = _column(chunks[f"/run/{M_id}/macro/rho"], "Tensor:data")
    arr = _tensor(tensors[-1])
    assert arr.shape == (60, n_t)
    np.testing.assert_array_equal(arr.ravel(), links["rho"].to_numpy())
    _verify(rec.path)
