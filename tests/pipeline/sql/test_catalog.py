"""The catalog's views and the metric SQL over them."""

import itertools

import pytest

from pipeline.errors import AcclabError
from pipeline.run.runner import build_config, ensure_batch
from pipeline.sql.catalog import open_catalog
from pipeline.sql.loader import run_metric, run_sql

RUN_COLUMNS = [
    "run_id",
    "batch_id",
    "case_id",
    "sweep_id",
    "simulator",
    "scenario",
    "experiment",
    "model",
    "a_max",
    "kind",
    "share",
    "placement",
    "pattern",
    "seed",
    "replicate",
    "dt_s",
    "duration_s",
    "count_window_start_s",
    "count_window_s",
    "created_at",
    "config_json",
    "code_version",
    "warnings",
]


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("data")
    for model in ("gipps", "iidm"):
        ensure_batch(d, "micro", build_config("micro", {"model": model, "record_every": 0}))
    ensure_batch(
        d,
        "micro",
        build_config("micro", {"n_vehicles": 5, "duration_s": 2.0, "replicates": 3, "share": 0.4}),
    )
    return d


def test_views_and_columns(data_dir):
    con = open_catalog(data_dir)
    cols = [r[0] for r in con.execute("describe runs").fetchall()]
    assert cols == RUN_COLUMNS
    assert con.execute("select count(*) from runs").fetchone()[0] == 5
    assert con.execute("select count(*) from links").fetchone()[0] == 0  # no macro yet
    # (run_id, veh_id, t) is unique in steps; vtype takes only the known values
    dup = con.execute(
        "select count(*) from "
        "(select run_id, veh_id, t from steps group by all having count(*) > 1)"
    ).fetchone()[0]
    assert dup == 0
    vtypes = {r[0] for r in con.execute("select distinct vtype from steps").fetchall()}
    assert vtypes <= {"ordinary", "acc", "cacc"}


def test_selection_restricts_every_view(data_dir):
    con = open_catalog(data_dir, where="model = 'gipps'")
    assert con.execute("select count(*) from runs").fetchone()[0] == 1
    run_ids = {r[0] for r in con.execute("select distinct run_id from events").fetchall()}
    assert len(run_ids) == 1
    with pytest.raises(AcclabError, match="bad run selection"):
        open_catalog(data_dir, where="no_such_column = 1")


def test_throughput_counts_crossings_strictly_inside_the_window(data_dir):
    con = open_catalog(data_dir, where="duration_s = 60 and model = 'iidm'")
    t = run_metric(con, "throughput").to_pylist()
    assert len(t) == 1 and t[0]["vehicles"] == 21 and t[0]["veh_per_min"] == 21.0
    assert t[0]["last_in_window_s"] < 60.0
    n_events = con.execute(
        "select count(*) from events where kind = 'detector' and t < 60"
    ).fetchone()[0]
    assert n_events == 21


def test_headways_are_differences_of_crossing_times(data_dir):
    con = open_catalog(data_dir, where="model = 'iidm' and duration_s = 60")
    rows = run_metric(con, "headways").to_pylist()
    assert rows[0]["position"] == 1 and rows[0]["headway_s"] is None
    for prev, row in itertools.pairwise(rows):
        assert row["headway_s"] == pytest.approx(row["t"] - prev["t"])
        assert row["flow_vph"] == pytest.approx(3600.0 / row["headway_s"])
        assert row["leader_vtype"] == prev["vtype"]


def test_malformed_sql_is_one_line_error(data_dir):
    con = open_catalog(data_dir)
    with pytest.raises(AcclabError) as exc:
        run_sql(con, "select * from nowhere")
    assert "\n" not in str(exc.value) and str(exc.value).startswith("SQL error")


def test_missing_data_dir(tmp_path):
    with pytest.raises(AcclabError, match=r"no data directory at .*--data-dir or ACCLAB_DATA"):
        open_catalog(tmp_path / "nope")
    (tmp_path / "file").write_text("x")
    with pytest.raises(AcclabError, match="is not a directory"):
        open_catalog(tmp_path / "file")


def test_a_materialized_view_is_computed_once_and_again_when_its_tunables_change(data_dir):
    # hires_events says `-- materialized: per connection`: a temporary table holds its rows;
    # a micro run's detector crossings (kind 'detector', at the first signal) are its 82s,
    # on the device the tunable discharge_signal names (read by detector_config)
    con = open_catalog(data_dir, where="model = 'iidm' and replicate = 0")
    crossings = con.execute("select count(*) from events where kind = 'detector'").fetchall()
    n = crossings[0][0]
    assert n > 0

    def devices(variables=None):
        sql = "select device, count(*) from hires_events where event_id = 82 group by all"
        return {r["device"]: r["count_star()"] for r in run_sql(con, sql, variables=variables)
                .to_pylist()}  # fmt: skip

    assert devices() == {"signal_1": n}
    temp = con.execute("select table_name from duckdb_tables() where temporary").fetchall()
    assert ("_materialized_hires_events",) in temp
    assert devices({"discharge_signal": "elsewhere"}) == {"elsewhere": n}
    assert devices() == {"signal_1": n}  # the variable restored: computed again
    # the rows are the file's own (the table skips the file's final sort; readers sort)
    from pipeline.sql.loader import metric_sql

    plain = con.connection.execute(metric_sql("hires_events")).fetchall()
    stored = con.execute("select * from hires_events").fetchall()
    assert len(stored) == len(plain) > n
    assert sorted(stored, key=repr) == sorted(plain, key=repr)


def test_unsorted_drops_only_the_files_final_sort():
    from pipeline.sql.loader import final_order, unsorted

    text = (
        "with final as (select x from t order by x limit 3)\nselect * from final\norder by x, y\n"
    )
    assert (
        unsorted(text) == "with final as (select x from t order by x limit 3)\nselect * from final"
    )
    # a last line that is not `select * from final order by ...` is kept as written
    other = "select x from t order by x"
    assert unsorted(other) == other
    assert final_order(text) == "order by x, y"
    assert final_order(other) == ""


def test_reading_a_materialized_view_by_name_gives_the_files_order(data_dir):
    from pipeline.sql.loader import metric_sql, read_table

    con = open_catalog(data_dir, where="model = 'iidm' and replicate = 0")
    by_name = [tuple(r.values()) for r in read_table(con, "hires_events").to_pylist()]
    plain = con.connection.execute(metric_sql("hires_events")).fetchall()
    assert len(plain) > 10 and by_name == plain


def test_a_connection_over_tables_creates_the_views_a_query_reads():
    """connect_tables: no metric view until a query reads one; then that view and the views
    it declares as inputs (transitively), nothing else; ``metric_views=True``: all of them."""
    from pipeline.sql.catalog import connect_tables
    from pipeline.sql.loader import load_queries

    def views(con) -> set[str]:
        listed = "select view_name from duckdb_views() where not internal"
        return {v for (v,) in con.connection.execute(listed).fetchall()} & set(queries.views)

    queries = load_queries()
    con = connect_tables()
    assert views(con) == set()
    assert con.execute("select count(*) from travel_times").fetchone() == (0,)

    def inputs(name: str) -> set[str]:  # the declared inputs, walked here by hand
        direct = set(queries.views[name].inputs) & set(queries.views)
        return {name}.union(*(inputs(n) for n in direct))

    assert views(con) == inputs("travel_times") and len(inputs("travel_times")) > 1
    assert views(connect_tables(metric_views=True)) == set(queries.views)
