"""Pieces every simulator shares: the frozen config base, batch identity and run ids.

Identity. A run's numbers are decided by its config, by the code of the simulator that
computed it, by the engine that code drives (SUMO for SUMO runs) and by the content of any
external input file (an external SUMO scenario). :meth:`FrozenConfig.identity` is all four,
and :meth:`FrozenConfig.identity_digest` names batches and runs, so a change to any of
them gives new ids and the store computes the experiment again instead of serving numbers
that older code made.

The code part is a digest of the simulator's package (``simulators/<name>/**.py``) and of
the shared contract (``eventlog/*.py``: the schemas and this file), taken over each file's
syntax tree with docstrings removed: a change of code, constants or defaults changes the
identity; a change of comments, docstrings, blank lines or formatting does not. That is
acceptable because none of those can change a number, and it keeps documentation work from
invalidating a store. Anything outside the package that a simulator imports (numpy, numba,
pyarrow) is not part of it: their versions are recorded in each manifest instead.
"""

from __future__ import annotations

import ast
import hashlib
import json
from functools import cache
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict

_EVENTLOG_DIR = Path(__file__).resolve().parent
_SIMULATORS_DIR = _EVENTLOG_DIR.parent / "simulators"


class FrozenConfig(BaseModel):
    """Base of every simulator config: immutable, unknown keys rejected, validated."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)

    def canonical_json(self) -> str:
        """The config as sorted, compact JSON: equal configs give equal strings."""
        return json.dumps(self.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))

    def digest(self) -> str:
        """12 hex digits of the SHA-256 of the canonical JSON (the config alone)."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()[:12]

    # -- identity: what decides the numbers ------------------------------------------------

    def simulator_package(self) -> str:
        """The package whose code computes this config (``micro`` for simulators.micro)."""
        parts = type(self).__module__.split(".")
        return parts[1] if len(parts) > 1 and parts[0] == "simulators" else parts[0]

    def engine_version(self) -> str:
        """The external engine the simulator drives; empty when it is acclab's own code."""
        return ""

    def input_files(self) -> list[Path]:
        """External files whose content decides the run (none by default)."""
        return []

    def identity_config(self) -> dict[str, Any]:
        """The config as it enters the identity: the canonical config, with the *paths* of
        external inputs replaced by their content (see :meth:`input_files`)."""
        return self.model_dump(mode="json")

    def identity(self) -> dict[str, Any]:
        """Everything that decides this config's numbers, as JSON-ready values."""
        return {
            "config": self.identity_config(),
            "code": code_digest(self.simulator_package()),
            "engine": self.engine_version(),
            "inputs": files_digest(tuple(self.input_files())),
        }

    def identity_digest(self) -> str:
        """12 hex digits naming the batch and its runs."""
        body = json.dumps(self.identity(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(body.encode()).hexdigest()[:12]

    def case_digest(self) -> str:
        """Like :meth:`identity_digest` but without the seed: runs of one *case* differ
        only in seed or ordering, and only such runs may be aggregated together."""
        ident = self.identity()
        ident["config"] = {k: v for k, v in ident["config"].items() if k != "seed"}
        body = json.dumps(ident, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(body.encode()).hexdigest()[:12]


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if (
                body
                and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)
            ):
                node.body = body[1:] or [ast.Pass()]
    return tree


def source_digest(text: str) -> str:
    """Digest of Python source by its syntax tree: comments, docstrings and formatting do
    not count."""
    tree = _strip_docstrings(ast.parse(text))
    return hashlib.sha256(ast.dump(tree, include_attributes=False).encode()).hexdigest()


@cache
def code_digest(package: str, root: Path = _SIMULATORS_DIR, contract: Path = _EVENTLOG_DIR) -> str:
    """16 hex digits over the code of ``simulators/<package>`` and the shared contract
    (``eventlog/*.py``, named ``eventlog/<file>`` in the digest)."""
    files = sorted((root / package).rglob("*.py")) if (root / package).is_dir() else []
    named = [(path.relative_to(root).as_posix(), path) for path in files]
    named += [(f"eventlog/{path.name}", path) for path in sorted(contract.glob("*.py"))]
    h = hashlib.sha256()
    for name, path in named:
        h.update(name.encode())
        h.update(source_digest(path.read_text()).encode())
    return h.hexdigest()[:16]


def sha256_file(path: Path) -> str:
    """SHA-256 (64 hex digits) of a file's bytes, read in 1 MiB chunks; never cached (the
    store's deep verification relies on reading the bytes again)."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@cache
def _file_digest(path: Path, size: int, mtime_ns: int) -> str:
    return sha256_file(path)


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes (cached while its size and mtime stay the same)."""
    st = path.stat()
    return _file_digest(path.resolve(), st.st_size, st.st_mtime_ns)


def files_digest(paths: tuple[Path, ...]) -> str:
    """One digest over several files' names (not directories) and contents; '' for none."""
    if not paths:
        return ""
    h = hashlib.sha256()
    for path in sorted(paths, key=lambda p: p.name):
        h.update(path.name.encode())
        h.update(file_digest(path).encode())
    return h.hexdigest()[:16]


def engine_version(simulator: str) -> str:
    """The external engine a simulator drives, as installed: ``eclipse-sumo X, libsumo Y``
    for SUMO (read from the wheels' metadata, without importing SUMO); empty for acclab's
    own models."""
    if simulator != "sumo":
        return ""
    return _sumo_version()


@cache
def _sumo_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    parts = []
    for dist in ("eclipse-sumo", "libsumo"):
        try:
            parts.append(f"{dist} {version(dist)}")
        except PackageNotFoundError:
            parts.append(f"{dist} missing")
    return ", ".join(parts)


def current_code(simulator: str) -> dict[str, str]:
    """The code and engine parts of the identity that the installed code gives now."""
    return {"code": code_digest(simulator), "engine": engine_version(simulator)}


def run_id_for(simulator: str, digest: str, replicate: int) -> str:
    """Deterministic run id: same identity and replicate, same id (``micro-3f9a...-r007``)."""
    return f"{simulator}-{digest}-r{replicate:03d}"
