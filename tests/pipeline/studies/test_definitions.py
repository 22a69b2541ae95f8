"""Each study is declared once: its figures, report sections, views and command agree with
the figures, report, SQL and CLI that use it."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest
from typer.testing import CliRunner

import cli
from pipeline import studies
from pipeline.errors import AcclabError
from pipeline.outputs import figures, report
from pipeline.sql.loader import metric_names
from pipeline.store import studies as records
from pipeline.studies import arterial


def test_figures_and_report_sections_read_the_study_that_declares_them(tmp_path: Path):
    for name in studies.PAPER_STUDIES:
        declared = set(studies.DEFINITIONS[name].figures)
        assert declared == {f for f, spec in figures.FIGURES.items() if spec.study == name}
    # every figure is some study's
    assert {f for n in studies.PAPER_STUDIES for f in studies.DEFINITIONS[n].figures} == set(
        figures.FIGURES
    )
    # on an empty store each report section says which study it lacks
    (tmp_path / "empty").mkdir()
    built = report.build_report(tmp_path / "empty", figure_source=None)
    not_run = {t.key: t.not_run for t in built.tables}
    for name in studies.PAPER_STUDIES:
        for key in studies.DEFINITIONS[name].report_sections:
            assert f"study '{name}' is not in the store" in not_run[key], key
    claimed = [k for n in studies.PAPER_STUDIES for k in studies.DEFINITIONS[n].report_sections]
    assert sorted(claimed) == sorted(not_run)  # every section belongs to one study


def test_the_views_a_study_reads_exist():
    known = {*metric_names(), "runs", "steps", "events", "links"}
    for definition in studies.DEFINITIONS.values():
        assert set(definition.views) <= known, definition.name


def test_commands_are_derived_from_the_parameters():
    pen = studies.definition("penetration")
    assert pen.command(pen.parse({})) == "acclab reproduce penetration"
    assert (
        pen.command(pen.parse({"orderings": 7, "seed": 2}))
        == "acclab reproduce penetration --orderings 7 --seed 2"
    )
    assert studies.definition("throughput") is studies.definition("table3")
    art = studies.definition("arterial")
    params = art.params.model_construct(
        scenario="/x/city/run.sumocfg", seeds=[3, 4], duration_s=600.0, shares=[0.5],
        platoon_links=["85", "e2"], options={"network": "repaired"},
    )  # fmt: skip
    assert art.command(params) == (
        "acclab reproduce arterial --scenario /x/city/run.sumocfg --seed 3 --seed 4 "
        "--duration 600 --share 0.5 --platoon-links 85,e2 --set network=repaired"
    )


def test_bad_parameters_are_one_acclab_error_naming_the_flag():
    art = studies.definition("arterial")
    with pytest.raises(AcclabError, match=r"seeds \(--seed\): .*0 or more"):
        art.parse({"seeds": (1, -2)})
    with pytest.raises(AcclabError, match=r"shares \(--share\)"):
        art.parse({"shares": (0.0,)})
    with pytest.raises(AcclabError, match="share is set by the study"):
        art.parse({"options": {"share": 0.5}})
    with pytest.raises(AcclabError, match="orderings"):
        studies.definition("penetration").parse({"orderings": 0})
    with pytest.raises(AcclabError, match="bogus"):
        studies.definition("ordering").parse({"bogus": 1})
    with pytest.raises(AcclabError, match="unknown study 'nope'"):
        studies.definition("nope")


def test_platoon_links_are_edge_ids_as_strings():
    assert arterial._edges(85) == ("85",)
    assert arterial._edges("85, 86") == ("85", "86")
    assert arterial._edges([85, "a"]) == ("85", "a")
    assert arterial._edges("extra") == "extra"
    assert arterial._edges(None) is None and arterial._edges("auto") == "auto"
    with pytest.raises(ValueError, match="edge ids"):
        arterial._edges("none")


@pytest.mark.parametrize(
    "name", ["table3", "penetration", "macro", "arterial", "ordering-1a2b3c4d", "arterial-x"]
)
def test_built_in_names_are_reserved_for_sweeps(name):
    with pytest.raises(AcclabError, match="reserved"):
        studies.check_sweep_name(name)


def test_ordinary_sweep_names_are_free():
    for name in ("penetration-small", "cacc-iidm-red", "table3b"):
        assert studies.check_sweep_name(name) == name


def test_a_named_sweeps_derived_command_reproduces_it(tmp_path: Path):
    """The command `acclab studies` shows for a sweep made from Python runs the same sweep:
    same batches, same parameters (the record written by the CLI equals the API's)."""
    import acclab

    store = acclab.Store(tmp_path)
    store.sweep("micro", {"share": [0.0, 0.5]}, base={"model": "iidm", "record_every": 0,
                "kind": "cacc"}, replicates=2, name="two-shares", workers=1)  # fmt: skip
    first = records.load(tmp_path, "two-shares")
    assert first is not None and first.definition == "sweep"
    (command,) = store.studies().filter(store.studies()["study"] == "two-shares")["command"]
    argv = shlex.split(command)
    assert argv[:3] == ["acclab", "sweep", "micro"]
    r = CliRunner().invoke(cli.app, ["--data-dir", str(tmp_path), *argv[1:], "-f", "json"])
    assert r.exit_code == 0, r.output
    again = records.load(tmp_path, "two-shares")
    assert again is not None
    assert again.roles == first.roles and again.params == first.params
    assert list(first.roles.values()) == ["share=0.0", "share=0.5"]
    import json

    (row,) = json.loads(r.stdout)
    assert row["already_stored"] == 2 and row["ran"] == 0


def test_cli_and_python_api_run_the_same_study(tmp_path: Path):
    """`acclab reproduce throughput` and `acclab.Store.reproduce("throughput")` write the same
    record (definition, parameters, batches and roles) and return the same table."""
    import json

    import acclab

    table = acclab.Store(tmp_path / "api").reproduce("throughput", arrow=True)
    r = CliRunner().invoke(
        cli.app, ["--data-dir", str(tmp_path / "cli"), "reproduce", "throughput", "-f", "json"]
    )
    assert r.exit_code == 0, r.output
    a = records.load(tmp_path / "api", "table3")
    b = records.load(tmp_path / "cli", "table3")
    assert a is not None and b is not None
    assert (a.definition, a.params, a.roles) == (b.definition, b.params, b.roles)
    assert a.definition == "table3" and len(a.roles) == 18
    assert json.loads(r.stdout) == json.loads(json.dumps(table.to_pylist(), default=str))


def test_arms_default_to_the_scenario_link_sets_and_are_checked():
    art = studies.definition("arterial")
    assert art.parse({}).arms == ("none", "acc", "cacc_base", "cacc_extra")
    assert art.parse({"platoon_links": "auto"}).arms == ("none", "acc", "cacc_auto")
    assert art.parse({"platoon_links": "extra"}).arms == ("none", "acc", "cacc_base")
    # given in any order, run in the study's order
    assert art.parse({"arms": "cacc_auto,none"}).arms == ("none", "cacc_auto")
    assert "--arms acc,cacc_base" in art.command(art.parse({"arms": ["cacc_base", "acc"]}))
    assert "--arms" not in art.command(art.parse({}))
    with pytest.raises(AcclabError, match="unknown arm 'cacc'"):
        art.parse({"arms": "acc,cacc"})
    with pytest.raises(AcclabError, match="the CACC arm is cacc_base"):
        art.parse({"platoon_links": "a,b", "arms": "cacc_auto"})
    specs = arterial.specs(art.parse({"arms": "acc,cacc_extra", "seeds": (1, 2)}))
    assert [s.name for s in specs] == ["arterial-acc", "arterial-cacc"]
    assert specs[1].grid["platoon_links"] == ["extra"]
