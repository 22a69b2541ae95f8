"""queries/final/auto_links_summary.sql on hand-made trips: two seeds, CACC on the base
links and on an explicit edge list; differences by hand (auto minus base)."""

import json

import pytest


def _trip(run, veh, vtype, travel_s):
    return [
        {"run_id": run, "t": 0.0, "kind": "depart", "source": "e", "veh_id": veh,
         "vtype": vtype, "v": None, "gap": None, "detail": "route=A"},
        {"run_id": run, "t": travel_s, "kind": "arrive", "source": "e", "veh_id": veh,
         "vtype": vtype, "v": None, "gap": None, "detail": None},
    ]  # fmt: skip


# (run, seed, links, [(vtype, travel_s)])
RUNS = [
    ("b1", 1, "base", [("cacc", 100.0), ("ordinary", 120.0)]),
    ("x1", 1, ["m1", "m2"], [("cacc", 90.0), ("ordinary", 130.0)]),
    ("b2", 2, "base", [("cacc", 110.0), ("ordinary", 110.0)]),
    ("x2", 2, ["m1", "m2"], [("cacc", 104.0), ("ordinary", 100.0)]),
    ("e2", 2, "extra", [("cacc", 50.0)]),  # the extra links pair with nothing here
]


@pytest.fixture
def rows(log):
    runs = log.runs_table([
        {"run_id": r, "case_id": f"c-{json.dumps(links)}", "seed": seed, "simulator": "sumo",
         "kind": "cacc", "share": 0.5, "config_json": json.dumps({"platoon_links": links})}
        for r, seed, links, _ in RUNS
    ])  # fmt: skip
    events = [e for r, _, _, trips in RUNS for i, (v, s) in enumerate(trips)
              for e in _trip(r, i, v, s)]  # fmt: skip
    con = log.connect(runs, events)
    return {r["vtype"]: r for r in log.query(con, "auto_links_summary")}


def test_same_seed_differences_auto_minus_base(rows):
    assert set(rows) == {"all", "ordinary", "cacc"}
    cacc = rows["cacc"]
    assert (cacc["auto_edges"], cacc["n_seeds"], cacc["seeds"]) == ("m1,m2", 2, [1, 2])
    assert cacc["diffs_s"] == [-10.0, -6.0]
    assert (cacc["mean_base_s"], cacc["mean_auto_s"], cacc["mean_diff_s"]) == (105, 97, -8)
    assert rows["ordinary"]["diffs_s"] == [10.0, -10.0]
    assert rows["all"]["diffs_s"] == [0.0, -8.0]  # run means: 110 -> 110, 110 -> 102
