"""The data tests of queries/tests (dbt singular tests) on a hand-made log that breaks each
rule once; tests/pipeline/sql/test_data_tests.py runs them over real stores."""

import pyarrow as pa

from pipeline.sql.loader import load_queries, run_sql


def test_the_data_tests_can_fail(log):
    """Each SQL data test returns the rows a hand-made log breaks (so a pass means something)."""
    runs = log.runs_table([{"run_id": "a-r000"}, {"run_id": "a-r000"}])  # a duplicate run id
    events = [{**log.detector_events("ghost", [1.0])[0], "kind": "wrong_kind"}]
    steps = [
        log.step_row("a-r000", 1.0, 1, vtype="truck", platoon_role="follower", platoon_id=7),
        log.step_row("a-r000", 1.0, 1, vtype="acc"),
    ]
    con = log.connect(runs, events, steps)
    con.register("batches", pa.table({"batch_id": pa.array([], pa.string())}))
    con.register(
        "study_batches",
        pa.table({"study_id": ["s"], "name": ["n"], "batch_id": ["gone"], "role": ["r"]}),
    )
    tests = load_queries().tests
    rows = {name: run_sql(con, sql.text).to_pylist() for name, sql in tests.items()}
    assert rows["unique_run_ids"] == [{"run_id": "a-r000", "n_rows": 2}]
    assert [r["problem"] for r in rows["runs_belong_to_batches"]] == ["batch not in batches"] * 2
    assert rows["unique_steps_keys"] == [{"run_id": "a-r000", "veh_id": 1, "t": 1.0, "n_rows": 2}]
    assert {(r["table_name"], r["column_name"], r["value"]) for r in rows["accepted_values"]} == {
        ("events", "kind", "wrong_kind"),
        ("steps", "vtype", "truck"),
    }
    assert rows["log_rows_belong_to_runs"] == [
        {"table_name": "events", "run_id": "ghost", "n_rows": 1}
    ]
    assert [r["batch_id"] for r in rows["study_batches_exist"]] == ["gone"]
    assert [r["platoon_id"] for r in rows["platoon_followers_have_leaders"]] == [7]
