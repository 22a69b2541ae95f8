"""The section 4 reproductions on few orderings: structure, bounds and the paper's claims."""

import pytest

from pipeline import studies


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("repro")


def test_penetration_table(data_dir):
    rows = studies.reproduce(data_dir, "penetration", orderings=3, seed=1).tables.to_pylist()
    # 2 experiments x 2 kinds x 7 shares (0 and 100 % included) x 3 models
    assert len(rows) == 84
    by = {(r["experiment"], r["kind"], r["share"], r["model"]): r for r in rows}
    assert by[("free_road", "acc", 0.0, "gipps")]["median"] == 26  # Table 3
    assert by[("red_light", "cacc", 0.5, "iidm")]["orderings"] == 3
    assert by[("red_light", "cacc", 1.0, "iidm")]["orderings"] == 1
    for r in rows:
        assert r["q1"] <= r["median"] <= r["q3"]
        assert r["seeds"] == "1"  # every case records the seed of its orderings
    # equilibrium: 1440, 2400 and 3000 veh/h at 0 %, 100 % ACC, 100 % CACC
    assert by[("free_road", "acc", 0.0, "iidm")]["equilibrium_vpm"] == pytest.approx(24.0)
    assert by[("free_road", "acc", 1.0, "iidm")]["equilibrium_vpm"] == pytest.approx(40.0)
    assert by[("free_road", "cacc", 1.0, "iidm")]["equilibrium_vpm"] == pytest.approx(50.0)
    # red light: the 300 m link holds 300 / 8 = 37.5 equipped vehicles
    assert by[("red_light", "cacc", 1.0, "iidm")]["bound_vpm"] == pytest.approx(37.5)
    for r in rows:
        if r["experiment"] == "red_light":
            assert r["max"] <= r["link_capacity_vpm"]


def test_ordering_claims(data_dir):
    rows = studies.reproduce(data_dir, "ordering", orderings=5).tables.to_pylist()
    assert len(rows) == 24
    assert all(r["head25_beats_tail50"] for r in rows)
    assert all(r["interleave_gain_over_acc"] == 0 for r in rows)
    # at the tail, the first minute's vehicles are all ordinary: the 0 % count
    assert all(r["tail"] == r["baseline"] for r in rows)


@pytest.mark.slow
def test_arterial_study_options_and_shares_reach_every_run(tmp_path):
    """--share and --set make a study of their own, and every one of its runs has them."""
    import json

    from pipeline.sql.catalog import open_catalog
    from pipeline.store.studies import all_studies

    studies.reproduce(
        tmp_path, "arterial", seeds=(1,), duration_s=120.0, shares=(0.5,), workers=1,
        options={"equipped_model": "sumo_acc_cacc"},
    )  # fmt: skip
    (record,) = all_studies(tmp_path)
    assert record.study_id.startswith("arterial-sumo_acc_cacc-")
    assert len(record.roles) == 4  # 0 %, ACC 50 %, CACC 50 % base and extra
    con = open_catalog(tmp_path, study=record.study_id)
    configs = [json.loads(c) for (c,) in con.execute("select config_json from runs").fetchall()]
    assert {c["equipped_model"] for c in configs} == {"sumo_acc_cacc"}
    assert sorted({c["share"] for c in configs}) == [0.0, 0.5]
