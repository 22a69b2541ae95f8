"""CliRunner tests of every command, including the error paths (one line, exit 2)."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import polars as pl
import pytest
from typer.testing import CliRunner

from cli import app

ROOT = Path(__file__).resolve().parents[1]

runner = CliRunner()


def invoke(data_dir, *args):
    return runner.invoke(app, ["--data-dir", str(data_dir), *args])


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    r = invoke(
        d,
        "run",
        "micro",
        "--set",
        "model=gipps",
        "--set",
        "experiment=red_light",
        "--set",
        "kind=cacc",
        "--set",
        "share=0.5",
        "--replicates",
        "3",
        "--set",
        "n_vehicles=40",
    )
    assert r.exit_code == 0, r.output
    return d


def test_run_micro_prints_summary(data_dir):
    r = invoke(data_dir, "run", "micro", "--set", "model=iidm", "--steps", "none", "-f", "json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    assert rows[0]["detector"] == "x0" and rows[0]["vehicles"] == 21


def test_run_micro_table_output_names_the_batch(data_dir):
    r = invoke(
        data_dir,
        "run",
        "micro",
        "--set",
        "model=helly",
        "--set",
        "pattern=OAC",
        "--set",
        "placement=pattern",
        "--set",
        "detectors_m=[0,100]",
        "--steps",
        "every=10",
    )
    assert r.exit_code == 0, r.output
    assert "batch micro-" in r.stdout and "x100" in r.stdout
    again = invoke(
        data_dir,
        "run",
        "micro",
        "--set",
        "model=helly",
        "--set",
        "pattern=OAC",
        "--set",
        "placement=pattern",
        "--set",
        "detectors_m=[0,100]",
        "--steps",
        "every=10",
    )
    assert "already in the store" in again.stdout
    # the summary counts the detector events of the run (polars, from the store's Parquet);
    # no vehicle reaches x = 100 m without crossing x = 0 first
    (line,) = [ln for ln in again.stdout.splitlines() if "already in the store" in ln]
    batch_id = re.search(r"micro-[0-9a-f]+", line)[0]
    events = pl.read_parquet(data_dir / "store" / batch_id / "events.parquet")
    det = events.filter(pl.col("kind") == "detector")
    counts = {src: int(((g["t"] >= 0) & (g["t"] < 60)).sum())
              for (src,), g in det.group_by("source")}  # fmt: skip
    assert set(counts) == {"x0", "x100"} and 0 < counts["x100"] <= counts["x0"]
    for src, n in counts.items():
        assert re.search(rf"\b{src}\b.*\b{n}\b", again.stdout), (src, n, again.stdout)


def test_reproduce_throughput_json(table3_store, tmp_path):
    # the session's table3 store answers (the study's own runs are what it reads)
    shutil.copytree(table3_store, tmp_path, dirs_exist_ok=True)
    r = invoke(tmp_path, "reproduce", "throughput", "--format", "json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    assert len(rows) == 18 and sum(row["match"] for row in rows) == 17
    miss = [row for row in rows if not row["match"]]
    assert (miss[0]["model"], miss[0]["experiment"], miss[0]["a_max"]) == (
        "gipps",
        "red_light",
        1.5,
    )
    table = invoke(tmp_path, "reproduce", "throughput")
    assert "17 of 18 cells" in table.stdout


def test_runs_lists_the_catalog(data_dir):
    r = invoke(data_dir, "runs", "--format", "csv")
    assert r.exit_code == 0
    lines = r.stdout.splitlines()
    assert lines[0].startswith("run_id,simulator")
    # every run of the store's runs.parquet files (read with polars), once each
    listed = sorted(line.split(",")[0] for line in lines[1:])
    assert listed == sorted(_store(data_dir, "runs")["run_id"].to_list())
    assert len(listed) >= 3  # the fixture's 3 replicates, and what earlier tests added


def test_sql_query_and_file(data_dir, tmp_path):
    r = invoke(
        data_dir, "sql", "select count(*) as n from runs where model = 'gipps'", "-f", "json"
    )
    assert r.exit_code == 0 and json.loads(r.stdout) == [{"n": 3}]
    q = tmp_path / "q.sql"
    q.write_text("select kind, count(*) as n from events group by kind order by kind")
    r = invoke(data_dir, "sql", "--file", str(q), "-f", "csv")
    assert r.exit_code == 0 and r.stdout.startswith("kind,n\ndetector,")
    counted = dict(line.split(",") for line in r.stdout.splitlines()[1:])
    expected = _store(data_dir, "events")["kind"].value_counts()
    assert {k: int(n) for k, n in counted.items()} == dict(expected.iter_rows())


def test_analyze_throughput_and_headways(data_dir):
    r = invoke(data_dir, "analyze", "throughput", "--where", "model = 'gipps'", "-f", "json")
    assert r.exit_code == 0 and len(json.loads(r.stdout)) == 3
    # vehicles = detector x0 events with 0 <= t < 60 s, counted with polars from the store
    events = _store(data_dir, "events")
    x0 = events.filter((pl.col("kind") == "detector") & (pl.col("source") == "x0"))
    for row in json.loads(r.stdout):
        t = x0.filter(pl.col("run_id") == row["run_id"])["t"]
        assert row["vehicles"] == int(((t >= 0) & (t < 60)).sum()) > 20, row
    run_id = json.loads(r.stdout)[0]["run_id"]
    r = invoke(data_dir, "analyze", "headways", "--run", run_id, "-f", "json")
    rows = json.loads(r.stdout)
    assert r.exit_code == 0 and {row["run_id"] for row in rows} == {run_id}
    # headways: differences of the sorted crossing times of that run
    t = np.sort(x0.filter(pl.col("run_id") == run_id)["t"].to_numpy())
    x0_rows = [row for row in rows if row["detector"] == "x0"]
    assert [row["position"] for row in x0_rows] == list(range(1, len(t) + 1))
    assert x0_rows[0]["headway_s"] is None
    np.testing.assert_allclose([row["headway_s"] for row in x0_rows[1:]], np.diff(t), rtol=1e-12)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "micro", "--set", "model=idm"], "model"),
        (["run", "micro", "--set", "a_max_mps2=-1"], "greater than 0"),
        (["run", "micro", "--set", "experiment=tunnel"], "experiment"),
        (["run", "micro", "--set", "placement=sideways"], "placement"),
        (["run", "micro", "--set", "placement=pattern", "--set", "pattern=OAX"], "pattern"),
        (["run", "micro", "--set", "share=2"], "share"),
        (["run", "micro", "--steps", "sometimes"], "--steps"),
        (["run", "micro", "--config", "/no/such.toml"], "does not exist"),
        (["sql", "selec 1"], "SQL error"),
        (["sql"], "either a query or --file"),
        (["sql", "select 1", "--format", "xml"], "'xml' is not one of"),
        (["analyze", "throughput", "--run", "micro-nope-r000"], "no run"),
        (["analyze", "throughput", "--where", "bogus = 1"], "bad run selection"),
        (["runs", "--limit", "0"], "--limit"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(data_dir, args, message):
    before = sorted(p.name for p in (data_dir / "store").iterdir())
    r = invoke(data_dir, *args)
    assert r.exit_code == 2, r.output
    assert message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.output
    assert sorted(p.name for p in (data_dir / "store").iterdir()) == before


def test_missing_data_dir_is_exit_2(tmp_path):
    r = invoke(tmp_path / "absent", "runs")
    assert r.exit_code == 2 and "does not exist" in r.stderr and "ACCLAB_DATA" in r.stderr
    assert not (tmp_path / "absent").exists()


def test_toml_config_file(tmp_path):
    cfg = tmp_path / "exp.toml"
    cfg.write_text(
        'model = "helly"\nexperiment = "free_road"\na_max_mps2 = 2.5\nrecord_every = 0\n'
    )
    r = invoke(tmp_path / "d", "run", "micro", "--config", str(cfg), "-f", "json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)[0]["vehicles"] == 23  # Table 3: Helly, free road, a_max 2.5


def test_help_texts():
    r = runner.invoke(app, ["run", "micro", "--help"])
    assert r.exit_code == 0 and "a_max_mps2" in r.stdout and "placement" in r.stdout


def test_run_macro_and_paper_literal(tmp_path):
    r = invoke(tmp_path, "run", "macro", "--set", "model=iidm", "-f", "json")
    assert r.exit_code == 0, r.output
    # regression pin (docs/macro.md's table, this code's count; the equations are checked by
    # hand in tests/simulators/macro/test_kernel.py): default variant, IIDM, red light
    assert json.loads(r.stdout)[0]["vehicles"] == 19
    r = invoke(tmp_path, "run", "macro", "--set", "model=iidm", "--paper-literal", "-f", "json")
    assert json.loads(r.stdout)[0]["vehicles"] == 0  # as printed, IIDM never leaves the jam
    r = invoke(tmp_path, "run", "macro", "--set", "flux=bogus")
    assert r.exit_code == 2 and "flux" in r.stderr


def test_reproduce_macro_json(tmp_path):
    r = invoke(tmp_path, "reproduce", "macro", "-f", "json")
    assert r.exit_code == 0, r.output
    rows = {(row["model"], row["a_max"]): row for row in json.loads(r.stdout)}
    assert len(rows) == 9
    # micro: 21 where the paper's Table 3 prints 22 (pipeline/errata.md); macro_default 22 is
    # a regression pin of docs/macro.md's table (this code's count)
    assert rows[("gipps", 1.5)]["micro"] == 21 and rows[("gipps", 1.5)]["macro_default"] == 22
    assert rows[("iidm", 1.5)]["macro_paper_literal"] == 0
    # the paper's Table 3, red light (a_max 0.8, 1.5, 2.5), but for the erratum cell
    paper = {"gipps": (20, 22, 22), "iidm": (19, 21, 22), "helly": (20, 21, 22)}
    for model, counts in paper.items():
        for a_max, count in zip((0.8, 1.5, 2.5), counts, strict=True):
            want = 21 if (model, a_max) == ("gipps", 1.5) else count
            assert rows[(model, a_max)]["micro"] == want, (model, a_max)
        # as printed, IIDM's a = a_max (1 - g_d/g) = 0 at V = 0, g = g_min: no vehicle moves
        if model == "iidm":
            assert {rows[(model, a)]["macro_paper_literal"] for a in (0.8, 1.5, 2.5)} == {0}


@pytest.fixture(scope="module")
def table3_dir(table3_store, tmp_path_factory):
    d = tmp_path_factory.mktemp("table3")
    shutil.copytree(table3_store, d, dirs_exist_ok=True)
    return d


def test_view_writes_a_recording(table3_dir, tmp_path):
    run_ids = json.loads(invoke(table3_dir, "analyze", "throughput", "-f", "json").stdout)
    a, b = run_ids[0]["run_id"], run_ids[1]["run_id"]
    out_file = tmp_path / "two.rrd"
    r = invoke(table3_dir, "view", a, b, "--out", str(out_file))
    assert r.exit_code == 0, r.output
    assert out_file.stat().st_size > 10_000
    # read back: an entity tree per run, and the clock spans the runs' steps (read with
    # polars from the store's steps.parquet)
    from rerun.chunk import RrdReader

    paths, times = set(), []
    for chunk in RrdReader(out_file).stream():
        paths.add(chunk.entity_path)
        batch = chunk.to_record_batch()
        if "sim_time" in batch.schema.names:
            ns = batch.column("sim_time").cast("int64").drop_null()
            times += [n / 1e9 for n in ns.to_pylist()]
    for run_id in (a, b):
        assert any(run_id in p for p in paths), (run_id, sorted(paths)[:10])
    steps = _store(table3_dir, "steps").filter(pl.col("run_id").is_in([a, b]))
    assert max(times) == pytest.approx(steps["t"].max(), abs=1e-6)
    r = invoke(table3_dir, "view", "micro-nope-r000")
    assert r.exit_code == 2 and "no run" in r.stderr


@pytest.mark.slow
def test_plot_and_report(table3_dir, tmp_path):
    r = invoke(table3_dir, "plot", "trajectories-red", "--out", str(tmp_path))
    assert r.exit_code == 0, r.output
    png = next(tmp_path.glob("*.png"))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = invoke(table3_dir, "plot", "queues", "--out", str(tmp_path))
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1
    html = tmp_path / "report.html"
    r = invoke(table3_dir, "report", "--out", str(html), "--no-figures")
    assert r.exit_code == 0, r.output
    text = html.read_text()
    assert "Table 3" in text and "<img" not in text
    # the paper's Table 3 (17 of its 18 cells, pipeline/errata.md: Gipps red light a_max 1.5
    # gives 21 where the paper prints 22), as the report's note states it
    assert "17 of 18 cells equal the paper" in text


def test_analyze_discharge_fundamental_safety_compare(table3_dir):
    r = invoke(table3_dir, "analyze", "discharge", "--where", "experiment = 'free_road'", "-f",
               "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    body = json.loads(r.stdout)
    assert set(body) == {"saturation", "discharge", "discharge_pairs"}
    sat = {row["run_id"]: row for row in body["saturation"]}
    assert len(sat) == 9
    r = invoke(table3_dir, "analyze", "safety", "--where", "experiment = 'red_light'", "-f",
               "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    braking = {
        (b["model"], b["a_max"]): b["max_decel_m_per_s2"]
        for b in json.loads(r.stdout)["braking"]
        if b["vtype"] == "all"
    }
    # the paper's complaint: Helly brakes far harder than Gipps and IIDM (3.7 vs 1.5 m/s^2)
    assert braking[("helly", 1.5)] > braking[("iidm", 1.5)] + 1.5
    assert braking[("helly", 1.5)] > braking[("gipps", 1.5)] + 1.5
    r = invoke(table3_dir, "analyze", "fundamental", "--where", "model = 'iidm'", "-f", "csv")
    assert r.exit_code == 0 and r.stdout.count("\n") > 10
    import csv
    import io

    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    # the equilibrium curve against the paper's closed form q(k) = min(v_max k, (1 - k (g_min
    # + l)) / tau) (l = 5 m, v_max = 20 m/s; Tables 1 and 5), and its capacity 1 / theta_e:
    # 1440 veh/h for ordinary vehicles (theta_e = 2.5 s), 2400 ACC, 3000 CACC
    params = {"ordinary": (2.05, 4.0), "acc": (1.1, 3.0), "cacc": (0.8, 3.0)}
    for vtype, (tau_s, g_min_m) in params.items():
        eq = [row for row in rows if row["source"] == "equilibrium" and row["vtype"] == vtype]
        assert len(eq) > 10, vtype
        for row in eq:
            k = float(row["density_veh_per_km"]) / 1000
            q = 3600 * min(20.0 * k, (1 - k * (g_min_m + 5.0)) / tau_s)
            assert float(row["flow_veh_per_h"]) == pytest.approx(q, abs=1e-6), row
        top = max(float(row["flow_veh_per_h"]) for row in eq)
        assert top == pytest.approx({"ordinary": 1440, "acc": 2400, "cacc": 3000}[vtype])
    r = invoke(table3_dir, "compare", "--a", "model = 'gipps'", "--b", "model = 'iidm'", "-f",
               "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    through = [r for r in rows if r["metric"] == "vehicles" and r["key"] == "detector=x0"]
    assert through and through[0]["n_a"] == 6 and through[0]["n_b"] == 6
    r = invoke(table3_dir, "compare", "--a", "model = 'gipps'")
    assert r.exit_code == 2 and "selection B" in r.stderr


def test_run_sumo_and_its_errors(tmp_path):
    r = invoke(tmp_path, "run", "sumo", "--duration", "120", "--set", "share=0.5",
               "--set", "kind=cacc", "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    everyone = next(row for row in rows if row["route"] == "all" and row["vtype"] == "all")
    assert everyone["n_departed"] == everyone["n_arrived"] > 50
    assert everyone["teleports"] == 0 and everyone["collisions"] == 0
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "x.net.xml").write_text("<net><edge")
    (broken / "x.flows.xml").write_text("<routes/>")
    (broken / "x.turn.xml").write_text("<turns/>")
    for args, message in [
        (["--scenario-dir", str(tmp_path / "absent")], "does not exist"),
        (["--scenario-dir", str(broken)], "cannot read network"),
        (["--set", "platoon_links=m1,nosuchedge", "--set", "kind=cacc"], "unknown edge"),
        (["--set", "kind=bus"], "kind"),
    ]:
        r = invoke(tmp_path, "run", "sumo", "--duration", "60", *args)
        assert r.exit_code == 2, (args, r.output)
        assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_reproduce_arterial_short(tmp_path):
    r = invoke(tmp_path, "reproduce", "arterial", "--seed", "1", "--duration", "60",
               "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    body = json.loads(r.stdout)
    assert set(body) == {
        "table6_travel_times", "table7_platoon_links", "table6_beside_paper",
        "table7_beside_paper", "route_travel_times", "route_platoon_links", "spread",
        "bottleneck", "signal_performance", "paired",
        "verdicts", "verdict_summary", "segment_delays", "approach_service",
        "platoon_participation", "saturation_pairs", "auto_links", "why",
    }  # fmt: skip
    assert body["why"] and body["why"][0]["sentence"].startswith("Route A: at 0 %")
    # practitioners' terms: every signal's phases for each of the study's 10 cases, named by
    # arm (one seed each)
    perf = body["signal_performance"]
    cases = {(r["arm"], r["share_pct"]) for r in perf}
    assert cases == {("none", 0)} | {(arm, share) for arm in ("acc", "cacc_base", "cacc_extra")
                                     for share in (25, 50, 75)}  # fmt: skip
    assert {r["device"] for r in perf} == {"J1", "J2", "J3", "J4A", "J5A", "J4B", "J5B"}
    assert all(r["n_runs"] == 1 and 0 <= r["percent_aog"] <= 1 for r in perf)
    # one seed per case: no interval, so no claim can be told either way
    assert body["verdicts"] and {r["verdict"] for r in body["verdicts"]} == {"cannot tell"}
    # every verdict carries its power fields; with one seed there is no sd to compute them
    power = {"sd_diff_s", "mdd_s", "paper_diff_s", "paper_effect_s", "seeds_needed", "tost_p"}
    assert all(power | {"reason"} <= set(r) for r in body["verdicts"])
    assert {r["reason"] for r in body["verdicts"]} == {"one seed"}
    cacc_50 = next(r for r in body["verdicts"] if r["route"] == "A"
                   and r["evidence"] == "CACC - ACC at 50 %, all vehicles")  # fmt: skip
    assert cacc_50["paper_diff_s"] == 658 - 671  # Table 6, route A, 50 %, all vehicles
    assert all(r["n_seeds"] == 1 and r["t_low_s"] is None for r in body["paired"])
    table6 = body["table6_travel_times"]
    assert {row["share_pct"] for row in table6} == {0, 25, 50, 75}
    assert {row["class"] for row in table6} >= {"ordinary", "equipped", "all"}
    assert {row["share_pct"] for row in body["table7_platoon_links"]} == {25, 50, 75}
    # the paper's cells beside ours, typed from its Table 6: route A at 50 %, all vehicles
    beside = {(r["share_pct"], r["class"]): r for r in body["table6_beside_paper"]}
    ours = {(r["share_pct"], r["class"]): r for r in table6}
    cell = beside[(50, "all")]
    assert (cell["paper_a_acc_s"], cell["paper_a_cacc_s"]) == (671, 658)
    assert cell["a_acc_s"] == ours[(50, "all")]["a_acc_s"]
    assert all(row["n_runs"] == 1 for row in body["spread"])
    # cells recomputed from the store's Parquet files with polars (not the project's SQL):
    # travel time = arrive t - depart t, mean over the route's arrived vehicles of the class
    trips = _sumo_trips(tmp_path)
    assert len(trips["run_id"].unique()) == 10  # 0 % + (ACC, CACC) x 3 shares + 3 extra
    cells = {(row["share_pct"], row["class"]): row for row in table6}
    checked = 0
    for share, kind, links, column in [
        (0.0, None, None, "a_acc_s"),
        (0.0, None, None, "b_cacc_s"),  # a 0 % run fills both columns
        (0.5, "acc", None, "a_acc_s"),  # ACC runs have no platoon links
        (0.5, "cacc", "base", "b_cacc_s"),
        (0.75, "cacc", "base", "a_cacc_s"),
    ]:
        run = trips.filter(
            (pl.col("share") == share)
            & (pl.col("kind").is_null() if kind is None else pl.col("kind") == kind)
            & (True if links is None else pl.col("links") == links)
        )
        assert run["run_id"].n_unique() == 1
        on_route = run.filter(pl.col("route") == column[0].upper())
        pct = round(share * 100)
        for cls, rows in (
            ("all", on_route),
            ("ordinary", on_route.filter(pl.col("vtype") == "ordinary")),
            ("equipped", on_route.filter(pl.col("vtype") != "ordinary")),
        ):
            if rows.is_empty() or (pct, cls) not in cells:
                continue
            assert cells[(pct, cls)][column] == pytest.approx(rows["travel_s"].mean(), abs=0.051), (
                share,
                kind,
                cls,
                column,
            )  # the table rounds to 0.1 s
            checked += 1
    assert checked >= 8
    # conservation, against SUMO's own statistic-output of each run: departed = arrived +
    # teleported (the runs go on until the network is empty)
    for run_id, n_dep, n_arr, teleports in _departed_arrived(tmp_path):
        assert n_dep == n_arr + teleports > 0, run_id
    # the report shows this (non-default) arterial study's verdicts in a section of its own
    out = tmp_path / "r.html"
    r = invoke(tmp_path, "report", "--out", str(out))
    assert r.exit_code == 0, r.output
    text = out.read_text()
    assert "Verdicts on the paper&#x27;s travel-time claims — study arterial-" in text
    assert "(n = 1 seeds)" in text and "cannot tell" in text


def _store(data_dir, name: str) -> pl.DataFrame:
    """One table of every batch in the store, read with polars from the Parquet files."""
    files = sorted((data_dir / "store").glob(f"*/{name}.parquet"))
    return pl.concat([pl.read_parquet(f) for f in files], how="diagonal_relaxed")


def _sumo_trips(data_dir) -> pl.DataFrame:
    """Arrived SUMO vehicles: route (depart detail), vtype, travel_s = arrive t - depart t,
    with their run's share, kind and platoon links (from config_json)."""
    events = _store(data_dir, "events")
    departs = events.filter(pl.col("kind") == "depart").select(
        "run_id", "veh_id", "vtype", pl.col("t").alias("depart_t"),
        pl.col("detail").str.extract(r"route=([^;]*)").alias("route"),
    )  # fmt: skip
    arrives = (
        events.filter(pl.col("kind") == "arrive")
        .group_by("run_id", "veh_id")
        .agg(pl.col("t").min().alias("arrive_t"))
    )
    runs = _store(data_dir, "runs").select(
        "run_id", "share", "kind",
        pl.col("config_json").str.json_path_match("$.platoon_links").alias("links"),
    )  # fmt: skip
    runs = runs.with_columns(
        pl.when(pl.col("share") == 0).then(None).otherwise(pl.col("kind")).alias("kind")
    )
    trips = departs.join(arrives, on=["run_id", "veh_id"]).join(runs, on="run_id")
    return trips.with_columns((pl.col("arrive_t") - pl.col("depart_t")).alias("travel_s"))


def _departed_arrived(data_dir) -> list[tuple[str, int, int, int]]:
    """Per run: departed and arrived vehicles (events), teleports (SUMO's statistic-output)."""
    events = _store(data_dir, "events")
    out = []
    for (run_id,), ev in events.group_by("run_id"):
        stats = ev.filter(pl.col("kind") == "sumo_statistics")["detail"].to_list()
        assert len(stats) == 1, run_id
        fields = dict(item.split("=") for item in stats[0].split(";"))
        n_dep = ev.filter(pl.col("kind") == "depart")["veh_id"].n_unique()
        n_arr = ev.filter(pl.col("kind") == "arrive")["veh_id"].n_unique()
        out.append((run_id, n_dep, n_arr, int(fields["teleports"])))
    return out


def test_micro_and_sumo_runs_share_one_store(table3_store, tmp_path):
    # veh_id is int32 in micro batches and a string in SUMO ones: the catalog unifies them
    shutil.copytree(table3_store, tmp_path, dirs_exist_ok=True)
    assert invoke(tmp_path, "run", "sumo", "--duration", "60", "-f", "json").exit_code == 0
    r = invoke(tmp_path, "sql", "select distinct simulator from runs order by 1", "-f", "csv")
    assert r.stdout == "simulator\nmicro\nsumo\n"
    r = invoke(tmp_path, "analyze", "throughput", "--where", "simulator = 'micro'", "-f", "json")
    # the paper's Table 3 sums to 397 vehicles (red light 189, free road 208); ours has the
    # one erratum cell (Gipps, red light, a_max 1.5: 21, not 22): SUMO runs add nothing here
    assert sum(row["vehicles"] for row in json.loads(r.stdout)) == 397 - 1
    r = invoke(tmp_path, "plot", "trajectories-red", "--out", str(tmp_path / "figs"))
    assert r.exit_code == 0, r.output


def test_analyze_any_metric_with_a_tunable(table3_dir):
    r = invoke(table3_dir, "analyze", "metric", "equilibrium", "--where", "model = 'iidm'",
               "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    at_half = [row for row in rows if row["share"] == 0.5 and row["experiment"] == "red_light"]
    assert at_half and all(row["lanes"] == 1 for row in at_half)
    # the paper's eqs. modified_headway and modified_max_flow2 at lambda = 0.5 (Tables 1, 5;
    # Delta = 300 m, k = 1 lane), worked by hand: ACC theta = 0.5 1.1 + 0.5 2.05 + (1.5 + 2 +
    # 5)/20 = 2.0 s, 60/theta = 30 veh/min < 300/8.5 = 35.29; CACC theta = 0.4 + 1.025 + 0.425
    # = 1.85 s, 60/1.85 = 32.43 veh/min < 35.29
    by_kind = {row["kind"]: row for row in at_half}
    assert by_kind["acc"]["theta_s"] == pytest.approx(2.0)
    assert by_kind["acc"]["flow_vpm"] == pytest.approx(30.0)
    assert by_kind["cacc"]["theta_s"] == pytest.approx(1.85)
    assert by_kind["cacc"]["flow_vpm"] == pytest.approx(60 / 1.85)
    assert by_kind["cacc"]["capacity_vpm"] == pytest.approx(300 / 8.5)
    r = invoke(table3_dir, "analyze", "metric", "equilibrium", "--var", "equilibrium_lanes=2",
               "-f", "json")  # fmt: skip
    two = json.loads(r.stdout)
    assert all(row["lanes"] == 2 for row in two)
    # k = 2 lanes doubles the link's capacity term only: 2 x 300/8.5 = 70.59 veh/min
    red = [row for row in two if (row["experiment"], row["kind"], row["share"])
           == ("red_light", "cacc", 0.5)]  # fmt: skip
    assert red and red[0]["capacity_vpm"] == pytest.approx(600 / 8.5)
    r = invoke(table3_dir, "analyze", "metric", "no_such_metric")
    assert r.exit_code == 2 and "'no_such_metric' is not one of" in r.stderr


# ---------------------------------------------------------------- issues 13 and 14


def _one_line(r, message: str) -> None:
    assert r.exit_code == 2, r.output
    assert message in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.output


def _files(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_a_data_directory_that_is_a_file(tmp_path):
    afile = tmp_path / "data"
    afile.write_text("not a store")
    for args in (["run", "micro", "--steps", "none"], ["runs"], ["sweep", "micro", "--set",
                 "share=0,0.5"], ["reproduce", "throughput"], ["run", "macro"]):  # fmt: skip
        _one_line(invoke(afile, *args), "is a file, not a directory")
    (tmp_path / "d2").mkdir()
    (tmp_path / "d2" / "store").write_text("")
    _one_line(invoke(tmp_path / "d2", "run", "micro", "--steps", "none"), "is a file")
    assert _files(tmp_path) == ["d2", "d2/store", "data"]


def test_an_unwritable_data_directory(tmp_path, data_dir):
    """As root permission bits never refuse, so: a directory of a read-only file system
    (/proc), and a copy of a real store made immutable with chattr +i (skipped where the
    file system or the container does not allow it)."""
    import shutil
    import subprocess

    _one_line(invoke("/proc/acclab-data", "run", "micro", "--steps", "none"), "not writable")
    copy = tmp_path / "ro"
    shutil.copytree(data_dir, copy)
    run_id = json.loads(invoke(copy, "runs", "-f", "json").stdout)[0]["run_id"]
    locked = [copy, copy / "store"]
    if subprocess.run(["chattr", "+i", *map(str, locked)], capture_output=True).returncode:
        pytest.skip("chattr +i is not available here")
    try:
        before = _files(copy)
        _one_line(
            invoke(copy, "run", "micro", "--steps", "none", "--set", "n_vehicles=7"),
            "not writable",
        )
        _one_line(invoke(copy, "sweep", "micro", "--set", "share=0,0.5"), "not writable")
        _one_line(invoke(copy, "view", run_id), "cannot create")
        assert invoke(copy, "runs").exit_code == 0  # reading still works
        assert _files(copy) == before
    finally:
        subprocess.run(["chattr", "-i", *map(str, locked)], check=False)


def test_failed_scheduler_and_bad_seed_write_nothing(tmp_path, monkeypatch):
    from pipeline.run import sweep as sweep_module

    monkeypatch.setitem(sweep_module.run_sweep.__kwdefaults__, "connect_timeout_s", 0.5)
    d = tmp_path / "data"
    r = invoke(d, "sweep", "micro", "--set", "share=0,0.5", "--scheduler", "tcp://127.0.0.1:1")
    _one_line(r, "cannot reach Dask scheduler")
    _one_line(invoke(d, "reproduce", "arterial", "--seed", "-1"), "--seed")
    assert not d.exists()


def test_directories_given_for_files(tmp_path, data_dir):
    _one_line(invoke(data_dir, "run", "micro", "--config", str(tmp_path)), "is a directory")
    _one_line(invoke(data_dir, "sweep", "micro", "--config", str(tmp_path)), "is a directory")
    _one_line(invoke(data_dir, "sql", "--file", str(tmp_path)), "is a directory")


def test_silent_acceptances_are_refused(data_dir, tmp_path):
    r = invoke(tmp_path, "sweep", "micro", "--set", "share=0,0.5", "--set", "share=0.25")
    _one_line(r, "--set share is given twice")
    _one_line(invoke(tmp_path, "run", "macro", "--set", "dt_s=0.1", "--set", "dt_s=0.2"),
              "given twice")  # fmt: skip
    _one_line(invoke(data_dir, "analyze", "metric", "equilibrium", "--var", "lanes=2"),
              "unknown variable 'lanes'")  # fmt: skip
    _one_line(invoke(tmp_path, "run", "micro", "--set", "pattern=" + "OAC" * 167), "501 vehicles")
    assert not tmp_path.joinpath("store").exists()


def test_a_pattern_implies_the_pattern_placement_and_is_never_cut(tmp_path):
    r = invoke(tmp_path, "run", "micro", "--set", "pattern=OAC", "--set", "n_vehicles=6",
               "--steps", "none", "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    config = json.loads(
        json.loads(invoke(tmp_path, "sql", "select config_json from runs", "-f", "json").stdout)[0][
            "config_json"
        ]
    )
    assert config["placement"] == "pattern" and config["pattern"] == "OAC"
    long = "OA" * 40  # 80 vehicles, all kept
    r = invoke(tmp_path, "run", "micro", "--set", f"pattern={long}", "--set", "n_vehicles=80",
               "--steps", "none")  # fmt: skip
    assert r.exit_code == 0, r.output
    r = invoke(tmp_path, "sql", "select pattern from runs where length(pattern) = 80", "-f", "csv")
    assert r.stdout.split() == ["pattern", long]


def test_choices_in_any_case(tmp_path):
    r = invoke(tmp_path, "run", "micro", "--set", "model=GIPPS", "--set", "experiment=Free_Road",
               "--set", "n_vehicles=5", "--steps", "none", "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    r = invoke(tmp_path, "sql", "select model, experiment from runs", "-f", "csv")
    assert r.stdout == "model,experiment\ngipps,free_road\n"
    # SUMO's names are upper case: idm passes the model check and the share check refuses
    r = invoke(tmp_path, "run", "sumo", "--set", "car_follow_model=idm", "--set", "share=2")
    _one_line(r, "share")
    assert "car_follow_model" not in r.stderr
    help_text = runner.invoke(app, ["run", "sumo", "--help"]).stdout
    assert "IDM|EIDM" in help_text


@pytest.mark.parametrize("simulator", ["micro", "macro", "sumo"])
def test_run_help_lists_every_config_field_with_its_default(simulator):
    import re

    from simulators.macro.config import MacroConfig
    from simulators.micro.config import MicroConfig
    from simulators.sumo.config import SumoConfig

    config = {"micro": MicroConfig, "macro": MacroConfig, "sumo": SumoConfig}[simulator]()
    r = runner.invoke(app, ["run", simulator, "--help"], env={"COLUMNS": "400"})
    assert r.exit_code == 0, r.output
    lines = {line.split()[0]: line for line in r.stdout.splitlines() if line.strip()}
    # the same three flags everywhere, and no per-field flag of the former micro command
    text = re.sub(r"\s+", " ", r.stdout)
    for flag in ("--set", "--seed", "--replicates", "--duration", "--config", "--format"):
        assert flag in text
    for gone in ("--a-max", "--placement", "--model", "--kind", "--share", "--vehicles"):
        assert gone not in text
    dumped = config.model_dump(mode="json")
    for name, value in dumped.items():
        if isinstance(value, dict):  # a nested model: one line per sub-field
            for sub, sub_value in value.items():
                shown = json.dumps(sub_value, separators=(",", ":"))
                assert f"= {shown}" in lines[f"{name}.{sub}"], (name, sub)
            continue
        if (simulator, name) == ("macro", "red_light_link"):
            value = None  # declared null, filled in by the config (110 in red_light)
        shown = value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))
        assert f"= {shown}" in lines[name], (name, lines.get(name))
    if simulator != "sumo":
        assert "gipps|iidm|helly = iidm" in lines["model"]  # the choices, from the config


def test_sweep_help_keeps_brackets():
    import re

    text = re.sub(r"\s+", " ", runner.invoke(app, ["sweep", "--help"]).stdout)
    assert "[base], [grid]" in text and "micro|macro|sumo" in text


def test_dotted_fields_keep_the_other_defaults(tmp_path):
    r = invoke(tmp_path, "run", "micro", "--set", "acc.tau_s=1.0", "--set", "share=1",
               "--set", "n_vehicles=5", "--steps", "none", "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    r = invoke(tmp_path, "sql", "select config_json from runs", "-f", "json")
    config = json.loads(json.loads(r.stdout)[0]["config_json"])
    assert config["acc"] == {"tau_s": 1.0, "g_min_m": 3.0}  # the paper's ACC g_min stays
    _one_line(invoke(tmp_path, "run", "micro", "--set", "acc.tau=1"), "no field 'tau'")
    _one_line(invoke(tmp_path, "run", "micro", "--set", "share.x=1"), "with sub-fields")
    _one_line(invoke(tmp_path, "run", "micro", "--seed", "1", "--set", "seed=2"), "give it once")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "micro", "--set", "share"], "--set takes FIELD=VALUE, not 'share'"),
        (["run", "macro", "--set", "=1"], "--set takes FIELD=VALUE, not '=1'"),
        (["run", "micro", "--set", "seed=1", "--set", "seed=2"], "--set seed is given twice"),
        (["sweep", "micro", "--set", "share="], "(no value)"),
        (["sweep", "micro", "--set", "share=0", "--set", "share=1"], "list every value once"),
        (["run", "micro", "--set", "pattern=[1"], "pattern"),  # text, refused by the config
        (["run", "micro", "--set", "label=a=b"], "label"),  # no such field: the config says
        (["run", "micro", "--format", "xml"], "'xml' is not one of 'table', 'csv', 'json'"),
        (["sweep", "bus"], "'bus' is not one of 'micro', 'macro', 'sumo'"),
        (["plot", "nope"], "'nope' is not one of"),
        (["analyze", "metric", "nope"], "'nope' is not one of"),
        (["run", "micro", "--bogus"], "No such option: --bogus"),
    ],
)
def test_bad_flags_are_one_line_and_exit_2(tmp_path, args, message):
    _one_line(invoke(tmp_path, *args), message)
    assert not tmp_path.joinpath("store").exists()


def test_choices_are_case_insensitive_enums(data_dir, tmp_path):
    """Every choice (format, metric, simulator, figure) is accepted in another case and does
    what the lower-case one does; a value outside the choices is refused."""
    import cli

    assert [f.value for f in cli.Format] == ["table", "csv", "json"]
    assert [s.value for s in cli.Simulator] == ["micro", "macro", "sumo"]
    assert "all" in [f.value for f in cli.Figure] and "amax" in [f.value for f in cli.Figure]
    assert "throughput" in [m.value for m in cli.Metric]
    lower = invoke(data_dir, "analyze", "metric", "throughput", "-f", "json")
    upper = invoke(data_dir, "analyze", "metric", "ThroughPut", "-f", "JSON")
    assert lower.exit_code == 0 and upper.exit_code == 0, upper.output
    assert json.loads(upper.stdout) == json.loads(lower.stdout) != []
    bad = invoke(data_dir, "runs", "-f", "xml")
    assert bad.exit_code == 2 and "'xml' is not one of" in bad.stderr
    # the simulator: MICRO runs the micro simulator (its batch, then found again)
    sweep = ["sweep", "--set", "model=iidm", "--set", "n_vehicles=10", "--replicates", "1",
             "--workers", "1", "-f", "json"]  # fmt: skip
    first = invoke(tmp_path, sweep[0], "MiCrO", *sweep[1:])
    assert first.exit_code == 0, first.output
    assert json.loads(first.stdout)[0]["ran"] == 1
    again = invoke(tmp_path, sweep[0], "micro", *sweep[1:])
    assert json.loads(again.stdout)[0]["already_stored"] == 1
    # the figure: AMAX is the amax figure (which needs its study), not an unknown name
    amax = invoke(tmp_path, "plot", "AMAX", "--out", str(tmp_path / "figs"))
    assert amax.exit_code == 2 and "is not one of" not in amax.stderr
    assert "reproduce throughput" in amax.stderr  # the command that makes its study
    assert "is not one of" in invoke(tmp_path, "plot", "AMAXX").stderr


def test_every_command_goes_through_the_one_guard():
    """No command of cli.py catches an error itself: the root group's guard does."""
    import ast
    from pathlib import Path

    import cli

    tree = ast.parse(Path(cli.__file__).read_text())
    handlers = [n for n in ast.walk(tree) if isinstance(n, ast.Try)]
    guard_fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "guard")
    group = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Guarded")
    inside = {id(n) for n in (*ast.walk(guard_fn), *ast.walk(group))}
    outside = [n.lineno for n in handlers if id(n) not in inside]
    assert all(_is_import_fallback(tree, line) for line in outside), outside


def _is_import_fallback(tree, line):
    import ast

    node = next(n for n in ast.walk(tree) if isinstance(n, ast.Try) and n.lineno == line)
    return all(isinstance(b, ast.ImportFrom) for b in node.body)


def test_os_and_duckdb_errors_are_one_line(tmp_path, monkeypatch):
    import duckdb

    from pipeline import commands

    def missing(*args, **kwargs):
        raise FileNotFoundError(2, "No such file or directory", "/no/such/file")

    monkeypatch.setattr(commands, "list_studies", missing)
    _one_line(invoke(tmp_path, "studies"), "No such file or directory: /no/such/file")

    def broken(*args, **kwargs):
        raise duckdb.IOException("IO Error: cannot open\n  file x")

    monkeypatch.setattr(commands, "list_studies", broken)
    _one_line(invoke(tmp_path, "studies"), "cannot open")


def test_sigint_is_exit_130(tmp_path, monkeypatch):
    from pipeline import commands

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(commands, "list_studies", interrupted)
    r = invoke(tmp_path, "studies")
    assert r.exit_code == 130 and r.stderr.strip() == "interrupted (SIGINT)"


def test_penetration_title_keeps_brackets():
    import io

    import pyarrow as pa
    from rich.console import Console

    from pipeline.analysis.paper import MODELS
    from pipeline.commands.reproduce import print_penetration

    rows = [
        {"experiment": "red_light", "kind": "acc", "share": 0.5, "model": m, "median": 20.0,
         "q1": 19.0, "q3": 21.0, "orderings": 3, "equilibrium_vpm": 24.0,
         "link_capacity_vpm": 30.0, "seeds": "0"}
        for m in MODELS
    ]  # fmt: skip
    buf = io.StringIO()
    print_penetration(pa.Table.from_pylist(rows), "table", Console(file=buf, width=300))
    assert "median [q1-q3] over orderings" in buf.getvalue()
    assert "20 [19-21]" in buf.getvalue()


def test_tables_are_cut_at_50_rows(data_dir):
    all_rows = json.loads(invoke(data_dir, "analyze", "headways", "-f", "json").stdout)
    n = len(all_rows)
    assert n > 50
    r = invoke(data_dir, "analyze", "headways")
    assert r.exit_code == 0
    assert f"(50 of {n} rows shown;" in r.stdout and "--format csv" in r.stdout
    r = invoke(data_dir, "analyze", "headways", "--limit", "3")
    assert f"(3 of {n} rows shown;" in r.stdout
    r = invoke(data_dir, "analyze", "headways", "--all")
    assert "rows shown" not in r.stdout
    r = invoke(data_dir, "analyze", "headways", "-f", "csv")
    assert r.stdout.count("\n") == n + 1
    r = invoke(data_dir, "sql", "select * from events")
    assert "--out FILE" in r.stdout
    _one_line(invoke(data_dir, "sql", "select 1", "--limit", "0"), "--limit")


def test_list_cells_stay_on_one_line():
    import io

    import pyarrow as pa
    from rich.console import Console

    from pipeline.outputs.present import render

    table = pa.table({"run_id": ["r1"], "headways_s": [[1.25 + i / 100 for i in range(40)]]})
    buf = io.StringIO()
    render(table, "table", console=Console(file=buf, width=120))
    body = [line for line in buf.getvalue().splitlines() if "r1" in line]
    assert len(body) == 1 and "40 values]" in body[0]
    assert "[1.25, 1.26, 1.27" in body[0]


def test_runs_title_says_selected_of_total(data_dir):
    total = len(json.loads(invoke(data_dir, "runs", "-f", "json").stdout))
    r = invoke(data_dir, "runs", "--where", "model = 'gipps'")
    assert f"runs (3 selected of {total} in the store)" in r.stdout


def test_missing_store_says_where_it_looked(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["runs"])  # the default ./data
    _one_line(r, str(tmp_path / "data"))
    assert "--data-dir" in r.stderr and "ACCLAB_DATA" in r.stderr


def test_sweep_hint_selects_what_it_says(tmp_path):
    import re

    args = ["sweep", "micro", "--set", "share=0,0.5", "--set", "n_vehicles=5", "--steps", "none"]
    assert invoke(tmp_path, *args, "--name", "first").exit_code == 0
    # the same batches asked again by another sweep: already stored, under the first's id
    r = invoke(tmp_path, *args, "--name", "second")
    assert r.exit_code == 0, r.output
    # a named sweep is a study: the hint is --study NAME, and it selects exactly those runs
    m = re.search(r"select its (\d+) runs with --study (\S+)", r.stdout)
    assert m, r.stdout
    selected = json.loads(invoke(tmp_path, "runs", "--study", m.group(2), "-f", "json").stdout)
    assert len(selected) == int(m.group(1)) == 2
    # a big sweep names its batches through sweep_batches
    r = invoke(tmp_path, "sweep", "micro", "--set", "share=0,0.2,0.4,0.6,0.8,1",
               "--set", "n_vehicles=5", "--steps", "none")  # fmt: skip
    m = re.search(r'select its (\d+) runs with --where "(.*)"', r.stdout)
    assert m and "sweep_batches" in m.group(2)
    selected = json.loads(invoke(tmp_path, "runs", "--where", m.group(2), "-f", "json").stdout)
    assert len(selected) == int(m.group(1)) == 6


def test_the_example_sweep_file_runs(tmp_path):
    """docs/sweeps.md's example, with 2 orderings per point instead of 20."""
    import tomllib
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "sweep.toml"
    spec = tomllib.loads(example.read_text())
    points = 1
    for values in spec["grid"].values():
        points *= len(values)
    r = invoke(tmp_path, "sweep", "--config", str(example), "--replicates", "2", "--workers",
               "1", "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    (row,) = json.loads(r.stdout)
    assert row["batches"] == points == 18 and row["runs"] == 2 * points
    r = invoke(tmp_path, "sql", "select count(distinct model) as models, "
               "count(*) filter (where experiment <> 'red_light') as other from runs", "-f",
               "json")  # fmt: skip
    assert json.loads(r.stdout) == [{"models": 3, "other": 0}]


# ---------------------------------------------------------------- the root guard


def _threads(pid: int) -> int:
    from pathlib import Path

    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return 0
    return int(re.search(r"^Threads:\s+(\d+)", status, re.M).group(1))


@pytest.mark.parametrize("started", [False, True])
def test_ctrl_c_is_one_line_and_exit_130(data_dir, started):
    """SIGINT while the libraries load, and while DuckDB runs a long query (which DuckDB
    itself would turn into a RuntimeError or an "SQL error"): one line, exit 130, at once."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    cross = "select sum(a.range * b.range) from range(100000) a, range(100000) b"
    proc = subprocess.Popen(
        [sys.executable, str(root / "cli.py"), "--data-dir", str(data_dir), "sql", cross],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=root,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    if started:  # DuckDB's worker threads are up: the query runs
        while _threads(proc.pid) < 3 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        time.sleep(0.5)
    else:
        time.sleep(0.3)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip() == "interrupted (SIGINT)", err
    assert time.monotonic() - sent < 10


# Ctrl-C at the moments between the imports and the command, made exact: the process sends
# itself SIGINT from inside typer's work (a patched function), then goes on as it would
_SIGINT_AT = {
    # typer builds the command tree (tens of milliseconds)
    "building the commands": (
        "import typer.main\n"
        "build = typer.main.get_command\n"
        "def interrupted(app):\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    return build(app)\n"
        "typer.main.get_command = interrupted\n"
    ),
    # click parses the root options (typer itself answers a KeyboardInterrupt there with a
    # silent exit 130)
    "parsing the options": (
        "parse = cli.Guarded.make_context\n"
        "def interrupted(self, *args, **kwargs):\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    return parse(self, *args, **kwargs)\n"
        "cli.Guarded.make_context = interrupted\n"
    ),
    # the command has returned, typer is finishing
    "after the command": (
        "invoke = cli.Guarded.invoke\n"
        "def interrupted(self, ctx):\n"
        "    done = invoke(self, ctx)\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    return done\n"
        "cli.Guarded.invoke = interrupted\n"
    ),
}


@pytest.mark.parametrize("moment", list(_SIGINT_AT))
def test_ctrl_c_between_the_imports_and_the_command_is_one_line_and_130(tmp_path, moment):
    """After the imports and outside the command's guard (typer building the command tree,
    click parsing the root options, typer finishing after the command): a SIGINT is still
    one line and exit 130, never a traceback or a silent exit."""
    root = Path(__file__).resolve().parent.parent
    (tmp_path / "data" / "store").mkdir(parents=True)  # an empty store: `runs` succeeds
    code = (
        "import os, signal, sys\n"
        "import cli\n"
        + _SIGINT_AT[moment]
        + f"sys.argv = ['acclab', '--data-dir', {str(tmp_path / 'data')!r}, 'runs']\n"
        "cli.main()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=root, timeout=60)  # fmt: skip
    assert out.returncode == 130, out.stderr
    assert out.stderr.strip() == "interrupted (SIGINT)", out.stderr


def test_an_ignored_sigint_stays_ignored(tmp_path):
    """Started with SIGINT ignored (nohup, a shell's background job), acclab does not take
    it up: a SIGINT while typer builds the commands changes nothing, the command completes."""
    import signal

    root = Path(__file__).resolve().parent.parent
    (tmp_path / "data" / "store").mkdir(parents=True)
    code = (
        "import os, signal, sys\n"
        "import cli\n"
        + _SIGINT_AT["building the commands"]
        + f"sys.argv = ['acclab', '--data-dir', {str(tmp_path / 'data')!r}, 'runs']\n"
        "cli.main()\n"
    )

    def ignore_sigint() -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root,
                         timeout=60, preexec_fn=ignore_sigint)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "runs (0 in the store)" in out.stdout and "interrupted" not in out.stderr


def test_sigint_turned_into_an_sql_error_is_still_130(monkeypatch):
    """Code that wraps DuckDB's interrupt as an AcclabError ("SQL error: ...") on its way up
    does not decide the answer: the SIGINT noted by the guard does."""
    import cli as cli_module
    from pipeline.commands import query
    from pipeline.errors import AcclabError
    from pipeline.sql import sandbox

    def interrupted(*args, **kwargs):
        sandbox._Sigint.seen = True
        raise AcclabError("SQL error: INTERRUPT Error: Interrupted!")

    monkeypatch.setattr(query, "list_runs", interrupted)
    monkeypatch.setattr(cli_module.commands, "list_runs", interrupted)
    try:
        r = invoke("data", "runs")
    finally:
        sandbox._Sigint.seen = False
    assert r.exit_code == 130 and r.stderr.strip() == "interrupted (SIGINT)", r.stderr


def test_an_unexpected_error_is_one_line_exit_1_traceback_under_debug(tmp_path, monkeypatch):
    import cli as cli_module

    def broken(*args, **kwargs):
        raise TypeError("'NoneType' object is not subscriptable")

    monkeypatch.setattr(cli_module.commands, "list_studies", broken)
    r = invoke(tmp_path, "studies")
    assert r.exit_code == 1, r.output
    assert r.stderr.strip().splitlines() == [
        "internal error: TypeError: 'NoneType' object is not subscriptable "
        "(acclab --debug ... prints the traceback)"
    ]
    r = runner.invoke(app, ["--debug", "--data-dir", str(tmp_path), "studies"])
    assert r.exit_code == 1
    assert "Traceback" in r.stderr and "in broken" in r.stderr


def test_exports_never_truncate(tmp_path):
    pattern = "CO" * 30  # 60 characters
    r = invoke(tmp_path, "run", "micro", "--set", f"pattern={pattern}", "--set", "kind=cacc",
               "--steps", "none", "--duration", "2")  # fmt: skip
    assert r.exit_code == 0, r.output
    csv_rows = invoke(tmp_path, "runs", "-f", "csv").stdout.splitlines()
    header = csv_rows[0].split(",")
    assert csv_rows[1].split(",")[header.index("pattern")] == pattern
    rows = json.loads(invoke(tmp_path, "runs", "-f", "json").stdout)
    assert rows[0]["pattern"] == pattern


@pytest.mark.parametrize("damage", ["manifest", "half_events"])
def test_runs_never_lists_a_batch_damaged_after_indexing(tmp_path, damage):
    import pyarrow.parquet as pq

    r = invoke(tmp_path, "run", "micro", "--set", "n_vehicles=5", "--duration", "2")
    assert r.exit_code == 0, r.output
    listed = json.loads(invoke(tmp_path, "runs", "-f", "json").stdout)  # indexed, cached
    batch = listed[0]["batch_id"]
    path = tmp_path / "store" / batch
    if damage == "manifest":
        (path / "manifest.json").unlink()
    else:
        events = pq.read_table(path / "events.parquet")
        pq.write_table(events.slice(0, events.num_rows // 2), path / "events.parquet")
    r = invoke(tmp_path, "runs", "-f", "json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout) == []
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and batch in lines[0] and "quarantined" in lines[0], lines


def test_a_read_only_store_answers_what_it_holds(table3_store, tmp_path):
    """A fully cached study on a store that cannot be written (chattr +i: as root, mode bits
    never refuse) answers from the store; computing something new says so in one line."""
    d = tmp_path / "d"
    shutil.copytree(table3_store, d)
    first = invoke(d, "reproduce", "throughput", "-f", "json")
    assert first.exit_code == 0, first.output
    invoke(d, "runs")  # the index is written while it can be
    locked = [d, d / "store", d / "store" / "studies", d / "store" / ".index"]
    if subprocess.run(["chattr", "+i", *map(str, locked)], capture_output=True).returncode:
        pytest.skip("chattr +i is not available here")
    try:
        before = _files(d)
        again = invoke(d, "reproduce", "throughput", "-f", "json")
        assert again.exit_code == 0, again.output
        assert json.loads(again.stdout) == json.loads(first.stdout)
        _one_line(invoke(d, "run", "micro", "--set", "n_vehicles=7"), "cannot write the store")
        assert _files(d) == before
    finally:
        subprocess.run(["chattr", "-i", *map(str, locked)], check=False)
    shutil.rmtree(d)


def test_the_cli_starts_without_scipy_or_matplotlib():
    """Every command pays the CLI's imports: SciPy's statistics and matplotlib (most of two
    seconds) are imported by the commands that use them, not at start-up."""
    code = (
        "import sys, cli; "
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'matplotlib'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)  # fmt: skip
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_a_bad_acclab_workers_is_one_line_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("ACCLAB_WORKERS", "all")
    for args in (["sweep", "micro", "--set", "share=0,0.5"], ["reproduce", "ordering"]):
        _one_line(invoke(tmp_path / "d", *args), "ACCLAB_WORKERS must be a whole number")
        assert not (tmp_path / "d").exists() or _files(tmp_path / "d") == []
    assert "ACCLAB_WORKERS" in invoke(tmp_path, "sweep", "--help").stdout
