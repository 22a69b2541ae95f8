"""Study records: validated by their schema, quarantined with one line when garbled, never
replaced by another definition's record."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pipeline.errors import AcclabError
from pipeline.store import studies
from pipeline.store.store import QUARANTINE_DIR, STUDIES_DIR, store_root


def _good(data_dir: Path, study_id: str = "mine") -> studies.StudyRecord:
    return studies.save(
        data_dir, study_id, study_id, "sweep", {"grid": {"share": [0, 0.5]}},
        {"micro-aaa": "share=0", "micro-bbb": "share=0.5"},
    )  # fmt: skip


def test_a_record_keeps_its_definition_and_parameters_not_a_command(tmp_path: Path) -> None:
    _good(tmp_path)
    body = json.loads((store_root(tmp_path) / STUDIES_DIR / "mine.json").read_text())
    assert body["definition"] == "sweep" and body["params"] == {"grid": {"share": [0, 0.5]}}
    assert "command" not in body
    record = studies.load(tmp_path, "mine")
    assert record is not None
    assert record.roles == {"micro-aaa": "share=0", "micro-bbb": "share=0.5"}


GARBLED = {
    "csv": "x\n1\n",  # what `acclab sql ... --out <store>/studies/x.json` would write
    "list": "[]",
    "empty-object": "{}",
    "no-batches": json.dumps(
        {"study_id": "no-batches", "name": "n", "definition": "sweep", "params": {}, "batches": []}
    ),
    "wrong-types": json.dumps(
        {
            "study_id": "wrong-types",
            "name": "n",
            "definition": "sweep",
            "params": [],
            "batches": [{"batch_id": 3}],
        }
    ),
    "other-id": json.dumps(
        {"study_id": "mine", "name": "n", "definition": "sweep", "batches": [{"batch_id": "b"}]}
    ),
    "binary": b"\xff\xfe\x00".decode("latin-1"),
}


@pytest.mark.parametrize("case", sorted(GARBLED))
def test_a_garbled_record_is_one_line_and_set_aside(tmp_path: Path, capsys, case) -> None:
    _good(tmp_path)
    folder = store_root(tmp_path) / STUDIES_DIR
    (folder / f"{case}.json").write_text(GARBLED[case])
    capsys.readouterr()
    assert [r.study_id for r in studies.all_studies(tmp_path)] == ["mine"]
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and f"store/studies/{case}.json" in lines[0], lines
    assert "set aside" in lines[0]
    assert not (folder / f"{case}.json").exists()
    (aside,) = (store_root(tmp_path) / QUARANTINE_DIR).iterdir()
    assert (aside / f"{case}.json").read_text() == GARBLED[case]
    assert (aside / "reason.txt").read_text().strip()
    # once set aside, the store reads quietly, and load() of the id says "no record"
    assert studies.load(tmp_path, case) is None
    assert [r.study_id for r in studies.all_studies(tmp_path)] == ["mine"]
    assert capsys.readouterr().err == ""


def test_a_record_written_before_definitions_still_reads(tmp_path: Path) -> None:
    folder = store_root(tmp_path) / STUDIES_DIR
    folder.mkdir(parents=True)
    old = {"study_id": "penetration-1a2b3c4d", "name": "penetration", "params": {},
           "batches": [{"batch_id": "micro-x", "role": "r"}],
           "command": "acclab reproduce penetration --orderings 3", "created_at": ""}  # fmt: skip
    (folder / "penetration-1a2b3c4d.json").write_text(json.dumps(old))
    sweep = {**old, "study_id": "mine", "name": "mine",
             "command": "acclab sweep micro ... --name mine (spec sweep-1)"}  # fmt: skip
    (folder / "mine.json").write_text(json.dumps(sweep))
    found = {r.study_id: r.definition for r in studies.all_studies(tmp_path)}
    assert found == {"penetration-1a2b3c4d": "penetration", "mine": "sweep"}


def test_another_definitions_record_is_never_replaced(tmp_path: Path) -> None:
    studies.save(tmp_path, "arterial-x-run-1a2b3c4d", "arterial-x-run", "arterial", {},
                 {"sumo-a": "r"})  # fmt: skip
    with pytest.raises(AcclabError, match="of kind 'arterial', not 'sweep'"):
        studies.save(tmp_path, "arterial-x-run-1a2b3c4d", "x", "sweep", {}, {"micro-b": "r"})
    record = studies.load(tmp_path, "arterial-x-run-1a2b3c4d")
    assert record is not None and record.batch_ids == ["sumo-a"]


def test_read_only_store_ignores_a_bad_record_without_failing(tmp_path: Path, capsys) -> None:
    _good(tmp_path)
    bad = store_root(tmp_path) / STUDIES_DIR / "bad.json"
    bad.write_text("{")
    (store_root(tmp_path) / QUARANTINE_DIR).write_text("a file: the quarantine cannot be made")
    assert [r.study_id for r in studies.all_studies(tmp_path)] == ["mine"]
    err = capsys.readouterr().err
    assert "store/studies/bad.json" in err and "ignored" in err and bad.exists()
