"""The rules computed once: run_arms.sql (platoon arm, one treatment of an explicit edge list)
and run_windows.sql (the counting window), and that every file that needs them reads them
from there. Expected values by hand from the runs below."""

from __future__ import annotations

import json
import re

from pipeline.sql.loader import load_queries


def _config(links):
    return json.dumps({"platoon_links": links, "duration_s": 600.0})


RUNS = [
    # (run_id, kind, share, platoon_links) -> (links, arm, platoon_edges)
    ("zero-r000", "acc", 0.0, "base"),  # share 0: no CACC vehicle, whatever the config says
    ("acc-r000", "acc", 0.5, "base"),
    ("base-r000", "cacc", 0.5, "base"),
    ("extra-r000", "cacc", 0.5, "extra"),
    ("none-r000", "cacc", 0.5, "none"),
    ("list-r000", "cacc", 0.5, ["e1", "e2"]),
    ("absent-r000", "cacc", 0.25, None),
]
EXPECTED = {
    "zero-r000": ("none", "none", None),
    "acc-r000": ("none", "acc", None),
    "base-r000": ("base", "cacc_base", None),
    "extra-r000": ("extra", "cacc_extra", None),
    "none-r000": ("none", "cacc_none", None),
    "list-r000": ("base", "cacc_base", '["e1","e2"]'),
    "absent-r000": ("base", "cacc_base", None),  # SumoConfig's default
}


def test_run_arms_one_treatment_of_every_platoon_links_value(log):
    runs = log.runs_table([
        {"run_id": r, "simulator": "sumo", "kind": k, "share": s,
         "config_json": json.dumps({"duration_s": 600.0}) if links is None else _config(links)}
        for r, k, s, links in RUNS
    ])  # fmt: skip
    rows = {r["run_id"]: r for r in log.query(log.connect(runs), "run_arms")}
    got = {r: (row["links"], row["arm"], row["platoon_edges"]) for r, row in rows.items()}
    assert got == EXPECTED
    assert rows["list-r000"]["share_pct"] == 50
    # the context drops the study's axes: every run above has the same configuration less them
    assert len({row["context_id"] for row in rows.values()}) == 1


def test_counting_window_one_default_everywhere(log):
    # a SUMO-like run without a counting window: the window is its demand period (60 s)
    runs = log.runs_table([{"run_id": "s1", "simulator": "sumo", "count_window_s": None,
                            "duration_s": 60.0}])  # fmt: skip
    events = [
        *log.detector_events("s1", [10.0, 59.0, 60.0, 70.0]),
        log.signal_event("s1", 0.0, "signal_1", "G"),
    ]
    con = log.connect(runs, events)
    (window,) = log.query(con, "run_windows")
    assert (window["window_start_s"], window["window_s"], window["window_end_s"]) == (0, 60, 60)
    (count,) = log.query(con, "throughput")
    assert (count["vehicles"], count["first_after_window_s"]) == (2, 60.0)
    assert [r["in_window"] for r in log.query(con, "headways")] == [True, True, False, False]
    discharge = log.query(con, "discharge_headways", discharge_max_headway_s=100.0)
    assert [r["t_s"] for r in discharge] == [10.0, 59.0]


def test_rules_are_read_not_rewritten():
    """No file but run_arms.sql parses platoon_links, and none but run_windows.sql gives the
    counting window a default; every file needing them declares the intermediate view."""
    queries = load_queries()
    for sql in queries.files():
        body = "\n".join(line for line in sql.text.splitlines() if not line.startswith("--"))
        if sql.name != "run_arms":
            assert "$.platoon_links" not in body, sql.label
        if sql.name != "run_windows":  # a default for the window is decided there only
            assert not re.search(r"coalesce\(\s*(count_window|duration_s)", body), sql.label
    for name in ("travel_times", "platoon_links", "paired_travel_times", "travel_time_spread",
                 "platoons"):  # fmt: skip
        assert "run_arms" in queries.closure([name]), name
    for name in ("throughput", "headways", "discharge_headways", "macro_throughput"):
        assert "run_windows" in queries.views[name].inputs, name
