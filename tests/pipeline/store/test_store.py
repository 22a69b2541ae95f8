"""The store writes a batch whole or not at all, reproducibly."""

import json
import os
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pipeline.run.runner import batch_id_for, build_config, ensure_batch
from pipeline.sql.catalog import open_catalog
from pipeline.store import store
from simulators.micro.config import MicroConfig

SMALL = {"n_vehicles": 10, "duration_s": 5.0, "replicates": 2, "share": 0.5, "kind": "cacc"}


def test_batch_layout_and_manifest(tmp_path):
    info = ensure_batch(tmp_path, "micro", build_config("micro", SMALL))
    path = tmp_path / "store" / info.batch_id
    assert sorted(p.name for p in path.iterdir()) == [
        "events.parquet",
        "manifest.json",
        "runs.parquet",
        "steps.parquet",
    ]
    manifest = json.loads((path / "manifest.json").read_text())
    assert manifest["rows"] == {"runs": 2, "steps": 2 * 10 * 101, "events": info.rows["events"]}
    assert manifest["config"]["n_vehicles"] == 10 and manifest["seed"] == 0
    assert manifest["code_version"].startswith("0.1.0")
    assert set(manifest["sha256"]) == {"runs.parquet", "steps.parquet", "events.parquet"}
    assert manifest["timings_s"]["simulate"] > 0
    assert not info.cached


def test_same_config_same_bytes(tmp_path):
    config = build_config("micro", SMALL)
    a = ensure_batch(tmp_path / "a", "micro", config)
    b = ensure_batch(tmp_path / "b", "micro", config)
    ma = json.loads((a.path / "manifest.json").read_text())["sha256"]
    mb = json.loads((b.path / "manifest.json").read_text())["sha256"]
    assert ma["steps.parquet"] == mb["steps.parquet"]
    assert ma["events.parquet"] == mb["events.parquet"]


def test_second_request_is_answered_from_the_store(tmp_path):
    config = build_config("micro", SMALL)
    first = ensure_batch(tmp_path, "micro", config)
    again = ensure_batch(tmp_path, "micro", config)
    assert again.cached and again.run_ids == first.run_ids
    con = open_catalog(tmp_path)
    assert con.execute("select count(*) from runs").fetchone()[0] == 2


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    config = build_config("micro", SMALL)
    calls = []

    def failing(table, path, **options):
        calls.append(path.name)
        if len(calls) == 2:
            raise OSError("disk full")
        real(table, path, **options)

    real = store.write_parquet
    monkeypatch.setattr(store, "write_parquet", failing)
    with pytest.raises(OSError, match="disk full"):
        ensure_batch(tmp_path, "micro", config)
    assert list((tmp_path / "store").iterdir()) == []
    assert open_catalog(tmp_path).execute("select count(*) from runs").fetchone()[0] == 0


def test_stale_temporary_directory_is_ignored_then_removed(tmp_path):
    config = build_config("micro", SMALL)
    batch_id = batch_id_for("micro", config)
    stale = tmp_path / "store" / f".tmp-{batch_id}-{store.host_name()}-999999999-0"
    stale.mkdir(parents=True)
    (stale / "runs.parquet").write_bytes(b"half written")
    assert open_catalog(tmp_path).execute("select count(*) from runs").fetchone()[0] == 0
    ensure_batch(tmp_path, "micro", config)
    assert not stale.exists()
    assert [n for n in os.listdir(tmp_path / "store") if not n.startswith(".")] == [batch_id]


@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="needs Linux /proc")
def test_a_zombies_temporary_batch_is_removed(tmp_path):
    """A process that has exited but was never collected (a killed sweep's orphaned worker
    where PID 1 collects nothing) is gone: its temporary batch is removed."""
    import subprocess

    child = subprocess.Popen(["sleep", "0"])
    try:
        stat = Path(f"/proc/{child.pid}/stat")
        deadline = time.monotonic() + 10
        while stat.read_text().rsplit(")", 1)[1].split()[0] != "Z":  # exited, not waited for
            assert time.monotonic() < deadline
            time.sleep(0.01)
        assert not store.pid_alive(child.pid)
        root = tmp_path / "store"
        zombies = root / f".tmp-micro-eee-{store.host_name()}-{child.pid}-0"
        zombies.mkdir(parents=True)
        assert store.remove_stale_tmp(root) == [zombies] and not zombies.exists()
    finally:
        child.wait()
    assert store.pid_alive(os.getpid())
    assert not store.pid_alive(child.pid)  # collected: no such process


def test_two_hosts_share_a_store(tmp_path):
    """A host removes its own dead temporaries, never another host's live-looking ones,
    and anyone's past STALE_TMP_AGE_S."""
    root = tmp_path / "store"
    root.mkdir()
    me = store.host_name()
    mine_dead = root / f".tmp-micro-aaa-{me}-999999999-0"
    mine_alive = root / f".tmp-micro-bbb-{me}-{os.getpid()}-0"
    other_dead_pid = root / ".tmp-micro-ccc-otherhost-999999999-0"  # maybe alive there
    other_old = root / ".tmp-micro-ddd-otherhost-12345-0"
    for p in (mine_dead, mine_alive, other_dead_pid, other_old):
        p.mkdir()
    two_days_ago = time.time() - 2 * 24 * 3600
    os.utime(other_old, (two_days_ago, two_days_ago))
    removed = store.remove_stale_tmp(root)
    assert set(removed) == {mine_dead, other_old}
    assert mine_alive.exists() and other_dead_pid.exists()
    # a batch written meanwhile by "the other host" finishes and is read
    info = ensure_batch(tmp_path, "micro", build_config("micro", SMALL))
    assert other_dead_pid.exists()
    assert open_catalog(tmp_path).execute("select count(*) from runs").fetchone()[0] == len(
        info.run_ids
    )


def test_warning_has_its_own_column_and_config_json_stays_canonical(tmp_path):
    config = build_config("micro", {**SMALL, "dt_s": 0.25, "duration_s": 5.0})
    info = ensure_batch(tmp_path, "micro", config)
    assert info.warnings and "0.25 s" in info.warnings[0]
    manifest = json.loads((info.path / "manifest.json").read_text())
    assert manifest["warnings"] == list(info.warnings)
    con = open_catalog(tmp_path)
    stored, warnings = con.execute("select config_json, warnings from runs limit 1").fetchone()
    assert warnings == info.warnings[0]
    assert MicroConfig.model_validate_json(stored) == config  # the canonical config, whole
    fine = ensure_batch(tmp_path, "micro", build_config("micro", SMALL))
    assert fine.warnings == ()


def test_identity_covers_code(tmp_path, monkeypatch):
    """Changing a simulator's code gives a new batch id; the old batch is stale, not read."""
    from eventlog import identity as common

    config = build_config("micro", SMALL)
    old = ensure_batch(tmp_path, "micro", config)
    monkeypatch.setattr(common, "code_digest", lambda package, root=None: "edited-code")
    common._sumo_version.cache_clear()
    assert batch_id_for("micro", config) != old.batch_id
    con = open_catalog(tmp_path, notice=None)
    assert con.execute("select count(*) from runs").fetchone()[0] == 0  # the old one is stale
    fresh = ensure_batch(tmp_path, "micro", config)
    assert not fresh.cached and fresh.batch_id != old.batch_id
    con = open_catalog(tmp_path, include_stale=True)
    status = dict(con.execute("select batch_id, status from batches").fetchall())
    assert status == {old.batch_id: "stale", fresh.batch_id: "current"}


def test_identity_covers_the_engine(tmp_path, monkeypatch):
    """Another SUMO version (same config, same code) gives a new batch id; the batch of the
    old version is stale, not read, and current again once that version is back."""
    from eventlog import identity as common

    config = build_config("sumo", {"duration_s": 30.0, "max_time_s": 120.0, "share": 0.0})
    installed = config.identity()["engine"]
    assert installed.startswith("eclipse-sumo ") and "libsumo " in installed
    old = ensure_batch(tmp_path, "sumo", config)
    monkeypatch.setattr(common, "_sumo_version", lambda: "eclipse-sumo 0.0, libsumo 0.0")
    assert config.identity()["engine"] == "eclipse-sumo 0.0, libsumo 0.0"
    assert config.identity()["code"] == store.read_manifest(old.path)["identity"]["code"]
    assert batch_id_for("sumo", config) != old.batch_id
    con = open_catalog(tmp_path, include_stale=True, notice=None)
    assert dict(con.execute("select batch_id, status from batches").fetchall()) == {
        old.batch_id: "stale"
    }
    assert (
        open_catalog(tmp_path, notice=None).execute("select count(*) from runs").fetchone()[0] == 0
    )
    monkeypatch.undo()
    con = open_catalog(tmp_path, notice=None)
    assert con.execute("select batch_id from runs").fetchall() == [(old.batch_id,)]


def test_source_digest_ignores_comments_and_docstrings_only():
    from eventlog.identity import source_digest

    base = 'def f(x):\n    """Doc."""\n    return x + 1\n'
    assert source_digest(base) == source_digest(
        'def f(x):  # why\n    """Other words."""\n\n    return x + 1\n'
    )
    assert source_digest(base) != source_digest("def f(x):\n    return x + 2\n")


def test_code_digest_follows_a_changed_source_file(tmp_path):
    """A copy of the micro package: editing one source file changes the digest."""
    import shutil

    from eventlog import identity as common

    root = tmp_path / "simulators"
    shutil.copytree(Path(common.__file__).parent.parent / "simulators", root)
    digest = common.code_digest.__wrapped__  # uncached: a process caches its own code's digest
    before = {pkg: digest(pkg, root) for pkg in ("micro", "macro")}
    kernel = root / "micro" / "models.py"
    kernel.write_text(kernel.read_text() + "\nEXTRA_CONSTANT = 1\n")
    assert digest("micro", root) != before["micro"]
    assert digest("macro", root) == before["macro"]  # another simulator's code: unchanged
    edited = digest("micro", root)
    kernel.write_text(kernel.read_text() + "# a comment\n")
    assert digest("micro", root) == edited  # a comment is no change of code
    kernel.write_text(kernel.read_text().replace("\nEXTRA_CONSTANT = 1\n", "\n"))
    assert digest("micro", root) == before["micro"]  # the edit undone: the old digest


# ---------------------------------------------------------------- damaged stores


def _one_batch(tmp_path):
    info = ensure_batch(tmp_path, "micro", build_config("micro", SMALL))
    open_catalog(tmp_path, notice=None)  # indexed while intact
    return info


def _quarantined(tmp_path):
    folder = tmp_path / "store" / ".quarantine"
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


MANIFEST_DAMAGE = {
    "bad_manifest": ("{not json", "not valid JSON"),
    "list_manifest": ("[]", "holds a JSON list, not an object"),
    "empty_manifest": ("{}", "batch_id: Field required"),
    "no_rows_manifest": (None, "rows: Field required"),  # one key removed
}


def _damage(path: Path, damage: str) -> None:
    if damage == "truncate_steps":
        with (path / "steps.parquet").open("r+b") as f:
            f.truncate(1000)
    elif damage == "halve_events":
        events = pq.read_table(path / "events.parquet")
        store.write_parquet(events.slice(0, events.num_rows // 2), path / "events.parquet")
    elif damage == "delete_events":
        (path / "events.parquet").unlink()
    elif damage == "garbage_runs":
        (path / "runs.parquet").write_bytes(b"x" * 100)
    elif damage == "no_rows_manifest":
        body = json.loads((path / "manifest.json").read_text())
        del body["rows"]
        (path / "manifest.json").write_text(json.dumps(body))
    else:
        (path / "manifest.json").write_text(MANIFEST_DAMAGE[damage][0])


def _damage_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if "is damaged" in line]


@pytest.mark.parametrize(
    "damage",
    ["truncate_steps", "halve_events", "delete_events", "garbage_runs", *MANIFEST_DAMAGE],
)
def test_damaged_batch_is_quarantined_never_read(tmp_path, damage, capsys):
    info = _one_batch(tmp_path)
    path = info.path
    _damage(path, damage)
    capsys.readouterr()
    con = open_catalog(tmp_path, notice=None)  # the API's: quarantines are named all the same
    # the first read of the event logs checks the batch's files: it fails, leaves every view
    assert con.execute("select count(*) from events").fetchone()[0] == 0
    assert con.execute("select count(*) from runs").fetchone()[0] == 0
    assert con.execute("select count(*) from steps").fetchone()[0] == 0
    lines = _damage_lines(capsys.readouterr().err)
    assert len(lines) == 1, lines
    assert info.batch_id in lines[0] and "quarantined" in lines[0]
    if damage in MANIFEST_DAMAGE:
        assert MANIFEST_DAMAGE[damage][1] in lines[0]
    assert len(_quarantined(tmp_path)) == 1
    # recomputing restores it, byte for byte
    again = ensure_batch(tmp_path, "micro", build_config("micro", SMALL))
    assert not again.cached and again.batch_id == info.batch_id
    assert store.verify_batch(again.path, deep=True) is None
    assert open_catalog(tmp_path).execute("select count(*) from runs").fetchone()[0] == 2


@pytest.mark.parametrize("damage", ["halve_events", "list_manifest", "empty_manifest"])
def test_a_rerun_names_the_damage_it_recomputes(tmp_path, damage, capsys):
    """The batch is asked for again (reproduce, run, sweep) before any catalog saw it."""
    info = _one_batch(tmp_path)
    _damage(info.path, damage)
    capsys.readouterr()
    again = ensure_batch(tmp_path, "micro", build_config("micro", SMALL))
    lines = _damage_lines(capsys.readouterr().err)
    assert len(lines) == 1 and info.batch_id in lines[0], lines
    assert "quarantined" in lines[0] and "computing it again" in lines[0]
    assert not again.cached and store.verify_batch(again.path, deep=True) is None


def test_manifest_of_the_wrong_shape_is_refused_by_schema(tmp_path):
    info = _one_batch(tmp_path)
    body = json.loads((info.path / "manifest.json").read_text())
    assert store.read_manifest(info.path) == body
    for bad, message in [
        ({**body, "run_ids": body["run_ids"][:1]}, "1 run ids for 2 runs rows"),
        ({**body, "rows": {**body["rows"], "other": 3}}, "unknown tables"),
        ({**body, "sha256": {}}, "no SHA-256 for"),
        ({**body, "seed": "0"}, "seed"),
        ({**body, "timings_s": {}}, "no simulate time"),
    ]:
        (info.path / "manifest.json").write_text(json.dumps(bad))
        with pytest.raises(store.ManifestError, match=message):
            store.read_manifest(info.path)
        assert message.split()[0] in (store.verify_batch(info.path) or "")


def test_same_config_gives_the_same_parquet_bytes(tmp_path):
    """Every Parquet file of a batch (runs included: the write time is only in the manifest)
    is byte-identical in two stores made from the same config, micro and macro alike."""
    made = {}
    for name in ("a", "b"):
        made[name] = [
            ensure_batch(tmp_path / name, "micro", build_config("micro", SMALL)),
            ensure_batch(tmp_path / name, "macro", build_config("macro", {"duration_s": 5.0})),
        ]
        time.sleep(1.1)  # a second later: created_at (whole seconds) differs
    for a, b in zip(made["a"], made["b"], strict=True):
        assert a.batch_id == b.batch_id
        files = sorted(p.name for p in a.path.glob("*.parquet"))
        assert "runs.parquet" in files and "events.parquet" in files
        for name in files:
            assert (a.path / name).read_bytes() == (b.path / name).read_bytes(), name
        manifests = [json.loads((x.path / "manifest.json").read_text()) for x in (a, b)]
        assert manifests[0]["created_at"] != manifests[1]["created_at"]
        assert manifests[0]["sha256"] == manifests[1]["sha256"]
    # the time a batch was written still reaches the runs view, from the manifest
    created = open_catalog(tmp_path / "a").execute("select distinct created_at from runs")
    assert {r[0] for r in created.fetchall()} == {
        json.loads((i.path / "manifest.json").read_text())["created_at"] for i in made["a"]
    }


def test_missing_manifest_never_blocks_a_rerun(tmp_path):
    info = _one_batch(tmp_path)
    (info.path / "manifest.json").unlink()
    con = open_catalog(tmp_path)
    assert con.execute("select count(*) from events").fetchone()[0] == 0
    assert con.execute("select count(*) from runs").fetchone()[0] == 0
    again = ensure_batch(tmp_path, "micro", build_config("micro", SMALL))
    assert not again.cached and (again.path / "manifest.json").is_file()
    assert len(_quarantined(tmp_path)) == 1


def test_deep_verify_finds_a_same_size_change(tmp_path):
    info = _one_batch(tmp_path)
    file = info.path / "steps.parquet"
    data = bytearray(file.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte: same size, footer intact
    file.write_bytes(bytes(data))
    assert store.verify_batch(info.path) is None  # the cheap check cannot see it
    assert "SHA-256" in store.verify_batch(info.path, deep=True)


@pytest.mark.parametrize("garble", ["{}", "[]", '{"format": "3", "batches": 1}', "x"])
def test_an_index_of_the_wrong_shape_is_named_and_rebuilt(tmp_path, garble, capsys):
    from pipeline.store import index

    info = _one_batch(tmp_path)
    (tmp_path / "store" / index.INDEX_DIR / "index.json").write_text(garble)
    store._said.clear()
    capsys.readouterr()
    state = index.scan(tmp_path)
    assert state.ids().to_pylist() == [info.batch_id]
    assert state.runs.num_rows == 2 and not state.quarantined
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "index is damaged" in err[0] and "rebuilt" in err[0], err


def test_a_sweep_record_of_the_wrong_shape_is_named_and_ignored(tmp_path, capsys):
    folder = tmp_path / "store" / store.SWEEPS_DIR
    folder.mkdir(parents=True)
    (folder / "sweep-good.json").write_text('{"sweep_id": "sweep-good", "batch_ids": ["b1"]}')
    (folder / "sweep-bad.json").write_text('{"sweep_id": "sweep-bad"}')
    store._said.clear()
    assert store.sweep_batches(tmp_path) == [("sweep-good", "b1")]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sweep-bad.json" in err[0] and "batch_ids" in err[0]


@pytest.mark.parametrize(("setting", "synced"), [("1", True), ("0", False), (None, True)])
def test_acclab_fsync_0_skips_every_fsync_and_the_batch_is_whole(
    tmp_path, monkeypatch, setting, synced
):
    """A batch's files, its directory and the store directory are fsynced by default (and
    with ACCLAB_FSYNC=1); ACCLAB_FSYNC=0 (the test suite's setting) skips them all, and the
    batch is written and verifies the same."""
    if setting is None:
        monkeypatch.delenv("ACCLAB_FSYNC", raising=False)
    else:
        monkeypatch.setenv("ACCLAB_FSYNC", setting)
    synced_fds: list[int] = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced_fds.append(fd), real_fsync(fd))[1])
    info = ensure_batch(tmp_path, "micro", build_config("micro", SMALL))
    # the batch's Parquet files and manifest, its directory, the store: at least 5 syncs
    assert (len(synced_fds) >= 5) is synced and (len(synced_fds) == 0) is not synced
    assert store.verify_batch(info.path, deep=True) is None
