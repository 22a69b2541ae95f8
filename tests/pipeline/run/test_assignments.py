"""The one ``FIELD=VALUE`` parser (``--set``, ``--var``, the sweep's ``FIELD=V1,V2``)."""

from __future__ import annotations

import pytest

from pipeline.errors import AcclabError
from pipeline.run.assignments import format_set, parse_sets, split_values


def test_json_values_and_text_values():
    got = parse_sets(["share=0.5", "cah_enabled=false", "detectors_m=[0, 50]", "model=gipps",
                      "pattern=null", 'label="1"', "kind= cacc "])  # fmt: skip
    assert got == {"share": 0.5, "cah_enabled": False, "detectors_m": [0, 50], "model": "gipps",
                   "pattern": None, "label": "1", "kind": "cacc"}  # fmt: skip


def test_an_equals_sign_inside_the_value_belongs_to_it():
    assert parse_sets(["label=a=b", "where=x = 1"]) == {"label": "a=b", "where": "x = 1"}


@pytest.mark.parametrize("item", ["share", "=0.5", " =1", ""])
def test_a_missing_field_or_equals_sign_is_refused(item):
    with pytest.raises(AcclabError, match=r"--set takes FIELD=VALUE, not"):
        parse_sets([item])


def test_a_repeated_field_is_refused_in_both_forms():
    with pytest.raises(AcclabError, match="--set dt_s is given twice: give it once"):
        parse_sets(["dt_s=0.1", " dt_s =0.2"])
    with pytest.raises(AcclabError, match=r"share is given twice: list every value once"):
        parse_sets(["share=0,0.5", "share=0.25"], lists=True)
    with pytest.raises(AcclabError, match="--var x is given twice"):
        parse_sets(["x=1", "x=2"], "--var")


def test_the_list_form():
    got = parse_sets(["model=gipps,iidm", "detectors_m=[0,50],[0]", "share=0.25",
                      'label="a,b",c'], lists=True)  # fmt: skip
    assert got == {"model": ["gipps", "iidm"], "detectors_m": [[0, 50], [0]], "share": [0.25],
                   "label": ["a,b", "c"]}  # fmt: skip
    with pytest.raises(AcclabError, match=r"FIELD=V1,V2,\.\.\., not 'share=' \(no value\)"):
        parse_sets(["share="], lists=True)
    assert split_values(' a , ,b,{"k": [1,2]}') == ["a", "b", '{"k": [1,2]}']


@pytest.mark.parametrize("value", ["repaired", "1", 0.25, True, None, [0, 50], "a=b"])
def test_format_set_reads_back(value):
    text = format_set("field", value)
    assert text.startswith("--set field=")
    assert parse_sets([text.removeprefix("--set ")]) == {"field": value}
