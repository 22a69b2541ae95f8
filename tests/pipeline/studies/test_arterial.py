"""The arterial study on a user's scenario (real SUMO): a scenario without a signal is
studied with user-given platoon links, the study always prints, a failed study leaves no
sweep or study record, and two scenarios both called run.sumocfg are two studies."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
import sumolib
from typer.testing import CliRunner

import cli
from pipeline.store.store import STUDIES_DIR, SWEEPS_DIR, store_root

SUMOCFG = """<configuration>
  <input>
    <net-file value="net.net.xml"/>
    <route-files value="demand.rou.xml"/>
  </input>
  <time><begin value="0"/><end value="90"/></time>
</configuration>
"""


def _scenario(folder: Path, period_s: float) -> Path:
    """A 2 x 2 grid of priority junctions (no signal), two flows, ``run.sumocfg``."""
    folder.mkdir(parents=True)
    subprocess.run(
        [sumolib.checkBinary("netgenerate"), "--grid", "--grid.number", "2", "--grid.length",
         "150", "--default-junction-type", "priority", "--default.lanenumber", "1",
         "--no-turnarounds", "true", "-o", "net.net.xml"],
        cwd=folder, check=True, capture_output=True,
    )  # fmt: skip
    (folder / "demand.rou.xml").write_text(
        f'<routes><flow id="f1" begin="0" end="60" period="{period_s}">'
        '<route edges="A0A1 A1B1"/></flow>'
        f'<flow id="f2" begin="0" end="60" period="{period_s}">'
        '<route edges="B0B1 B1A1"/></flow></routes>'
    )
    (folder / "run.sumocfg").write_text(SUMOCFG)
    return folder / "run.sumocfg"


@pytest.fixture(scope="module")
def scenarios(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("scenarios")
    return _scenario(root / "city", 6.0), _scenario(root / "town", 4.0)


def invoke(data_dir: Path, *args: str):
    return CliRunner().invoke(cli.app, ["--data-dir", str(data_dir), *args])


def _records(data_dir: Path, folder: str) -> list[str]:
    path = store_root(data_dir) / folder
    return sorted(p.name for p in path.glob("*.json")) if path.is_dir() else []


@pytest.mark.slow
def test_no_signal_user_links_and_no_collision(scenarios, tmp_path: Path):
    city, town = scenarios
    data = tmp_path / "data"
    small = ["--seed", "1", "--share", "0.5", "--duration", "60"]
    # no signal: the automatic choice has nothing to choose; one line, no record left
    r = invoke(data, "reproduce", "arterial", "--scenario", str(city), *small)
    assert r.exit_code == 2, r.output
    assert len(r.stderr.strip().splitlines()) == 1 and "--platoon-links" in r.stderr
    assert _records(data, SWEEPS_DIR) == [] and _records(data, STUDIES_DIR) == []
    # the user's links: the study runs and prints every table, empty ones with the reason
    r = invoke(data, "reproduce", "arterial", "--scenario", str(city), *small,
               "--platoon-links", "A0A1,A1B1")  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "Traceback" not in r.output
    assert "empty (no trips on routes A and B" in r.stdout
    assert "plot and report read it with --study arterial=arterial-city-run-" in r.stdout
    # the same through --set, with a numeric-looking id kept as text
    r = invoke(data, "reproduce", "arterial", "--scenario", str(town), *small,
               "--set", "platoon_links=B0B1", "-f", "json")  # fmt: skip
    assert r.exit_code == 0, r.output
    body = json.loads(r.stdout)
    assert set(body) >= {"table6_travel_times", "paired", "verdict_summary"}
    # a scenario without routes A and B: Table 6 over all its vehicles and per class, the
    # paired differences and the verdicts on the route group 'all'
    groups = {(row["route"], row["class"]) for row in body["route_travel_times"]}
    assert {("all", "all"), ("all", "ordinary"), ("all", "equipped")} <= groups
    assert any(c.startswith("vclass:") for _, c in groups), groups
    assert body["paired"] and {row["route"] for row in body["paired"]} == {"all"}
    assert body["verdicts"] and {row["route"] for row in body["verdicts"]} == {"all"}
    listed = {row["study"]: row for row in json.loads(invoke(data, "studies", "-f", "json").stdout)}
    city_ids = [s for s in listed if s.startswith("arterial-city-run-")]
    town_ids = [s for s in listed if s.startswith("arterial-town-run-")]
    assert len(city_ids) == 1 and len(town_ids) == 1  # two run.sumocfg, two studies
    (city_id,) = city_ids
    assert listed[city_id]["status"] == "ready" and listed[city_id]["batches"] == 3
    assert listed[city_id]["command"] == (
        f"acclab reproduce arterial --scenario {city.resolve()} --seed 1 --duration 60 "
        "--share 0.5 --platoon-links A0A1,A1B1"
    )
    # the CACC runs platoon on exactly the links given
    r = invoke(data, "sql", "select distinct json_extract_string(config_json, '$.platoon_links')"
               " as links from runs where kind = 'cacc' and share > 0", "--study", city_id,
               "-f", "json")  # fmt: skip
    assert [json.loads(row["links"]) for row in json.loads(r.stdout)] == [["A0A1", "A1B1"]]


def test_same_file_edited_is_another_study(scenarios, tmp_path: Path):
    """The id covers the scenario's content: the same path with other demand is another
    study, and the first study's record stays."""
    from pipeline.studies import definition

    city, _ = scenarios
    art = definition("arterial")
    before = art.study_id(art.parse({"scenario": str(city), "seeds": (1,)}))
    copy = tmp_path / "city"
    copy.mkdir()
    for name in ("net.net.xml", "run.sumocfg", "demand.rou.xml"):
        (copy / name).write_bytes((city.parent / name).read_bytes())
    same = art.study_id(art.parse({"scenario": str(copy / "run.sumocfg"), "seeds": (1,)}))
    (copy / "demand.rou.xml").write_text(
        (copy / "demand.rou.xml").read_text().replace('period="6.0"', 'period="5.0"')
    )
    edited = art.study_id(art.parse({"scenario": str(copy / "run.sumocfg"), "seeds": (1,)}))
    assert before.startswith("arterial-city-run-") and same.startswith("arterial-city-run-")
    assert len({before, same, edited}) == 3  # another path, then other content
