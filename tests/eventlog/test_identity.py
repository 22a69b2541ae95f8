"""Batch identity: config, simulator code, engine version and external inputs by content."""

from __future__ import annotations

import shutil
from pathlib import Path

from simulators.micro import MicroConfig
from simulators.sumo.config import SumoConfig


def _scenario(folder: Path, flows: str) -> Path:
    folder.mkdir(parents=True)
    (folder / "x.net.xml").write_text("<net/>")
    (folder / "x.flows.xml").write_text(flows)
    (folder / "x.turn.xml").write_text("<turns/>")
    return folder


def test_external_scenario_is_keyed_by_content_not_path(tmp_path: Path) -> None:
    a = _scenario(tmp_path / "one" / "scen", '<routes><flow id="f" number="10"/></routes>')
    b = tmp_path / "two" / "scen"
    shutil.copytree(a, b)
    ca, cb = SumoConfig(scenario=str(a)), SumoConfig(scenario=str(b))
    assert ca.canonical_json() != cb.canonical_json()  # the config records where it is
    assert ca.identity_digest() == cb.identity_digest()  # the same files: the same experiment
    (b / "x.flows.xml").write_text('<routes><flow id="f" number="11"/></routes>')
    cb2 = SumoConfig(scenario=str(b))
    assert cb2.identity_digest() != ca.identity_digest()  # a changed flows file: a new one
    assert cb2.identity()["inputs"] != ca.identity()["inputs"]


def test_identity_parts() -> None:
    micro = MicroConfig()
    ident = micro.identity()
    assert set(ident) == {"config", "code", "engine", "inputs"}
    assert ident["engine"] == "" and ident["inputs"] == ""
    assert SumoConfig().identity()["engine"].startswith("eclipse-sumo 1.")
    # the seed is part of the identity, not of the case
    other = MicroConfig(seed=7)
    assert other.identity_digest() != micro.identity_digest()
    assert other.case_digest() == micro.case_digest()
    assert MicroConfig(model="gipps").case_digest() != micro.case_digest()


def test_sha256_file_reads_the_bytes_every_time(tmp_path: Path) -> None:
    """The store's checksum helper: hashlib over the whole file (several 1 MiB chunks), and
    not cached: a change that keeps size and mtime is still seen (deep verification)."""
    import hashlib
    import os

    from eventlog.identity import sha256_file

    f = tmp_path / "blob.bin"
    data = bytes(range(256)) * (5 * 4096 + 3)  # 5 MiB + 768 bytes
    f.write_bytes(data)
    assert sha256_file(f) == hashlib.sha256(data).hexdigest()
    st = f.stat()
    flipped = b"\x00" + data[1:]
    f.write_bytes(flipped)
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert sha256_file(f) == hashlib.sha256(flipped).hexdigest()


def test_code_digest_covers_the_eventlog_contract(tmp_path: Path) -> None:
    """A code change in a copy of eventlog/ changes every simulator's code digest; a comment
    does not; the simulators' code is still read from simulators/<package>."""
    from eventlog import identity

    contract = tmp_path / "eventlog"
    shutil.copytree(Path(identity.__file__).parent, contract)
    digest = identity.code_digest.__wrapped__  # uncached
    packages = ("micro", "macro", "sumo")
    before = {pkg: digest(pkg, contract=contract) for pkg in packages}
    assert before == {pkg: identity.code_digest(pkg) for pkg in packages}  # the copy is equal
    schema = contract / "schema.py"
    schema.write_text(schema.read_text() + "# a comment\n")
    assert {pkg: digest(pkg, contract=contract) for pkg in packages} == before
    schema.write_text(schema.read_text() + "EXTRA_CONSTANT = 1\n")
    after = {pkg: digest(pkg, contract=contract) for pkg in packages}
    assert all(after[pkg] != before[pkg] for pkg in packages)
    assert len(set(before.values())) == 3  # the packages' own code differs
