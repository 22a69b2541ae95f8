"""The stage layout (issue 12): imports go one way, read from the source with ``ast``.

The flow is simulators -> eventlog <- pipeline.store <- pipeline.sql <- pipeline.analysis
<- pipeline.outputs, with pipeline.run (the only stage that imports ``simulators``) beside
SQL/analysis/outputs, above the store, and the CLI glue (pipeline.commands, cli.py, the
``acclab`` Python API) on top. Every ``import`` and ``from ... import`` is checked,
including the lazy ones inside functions, and so is every ``importlib.import_module`` and
forkserver preload of a literal module name. Third-party and standard-library modules are
not stages and are ignored; a project module name that names no file (an import of a module
that moved, such as ``simulators.common``, now ``eventlog.identity``) is reported too.

Benchmarks may import every stage and the simulators: several of them time a simulator's
own kernel (benchmarks/macro.py, benchmarks/sumo.py), which no stage of the pipeline
offers. They are scanned all the same, so an import of a module that does not exist in
the tree is still reported.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

BELOW_OUTPUTS = {"analysis", "sql", "store", "eventlog", "errors"}
GLUE = {"commands", "run", "ingest", "outputs", *BELOW_OUTPUTS}

# stage -> the stages it may import (besides itself)
ALLOWED: dict[str, frozenset[str]] = {
    "eventlog": frozenset(),
    "simulators": frozenset({"eventlog"}),
    "errors": frozenset(),
    "pipeline": frozenset(),  # pipeline/__init__.py
    "store": frozenset({"eventlog", "errors"}),
    "sql": frozenset({"store", "eventlog", "errors"}),
    "analysis": frozenset({"sql", "store", "eventlog", "errors"}),
    "outputs": frozenset(BELOW_OUTPUTS),
    "run": frozenset({"simulators", "store", "eventlog", "errors"}),
    "ingest": frozenset({"store", "eventlog", "errors"}),  # logs no simulator wrote
    "commands": frozenset(GLUE),
    "cli": frozenset(GLUE),
    "acclab": frozenset({*GLUE, "cli"}),
    "benchmarks": frozenset({*GLUE, "cli", "acclab", "simulators"}),
}
PIPELINE_STAGES = ("store", "sql", "analysis", "outputs", "run", "ingest", "commands")
SCANNED = ("eventlog", "simulators", "pipeline", "acclab", "benchmarks", "cli.py")


def stage_of(module: str) -> str | None:
    """The stage of a dotted module name, or None for a module outside the project."""
    parts = module.split(".")
    if parts[0] in ("eventlog", "simulators", "acclab", "benchmarks", "cli"):
        return parts[0]
    if parts[0] != "pipeline":
        return None
    if len(parts) == 1:
        return "pipeline"
    if parts[1] == "errors":
        return "errors"
    if parts[1] in PIPELINE_STAGES:
        return parts[1]
    return f"unknown pipeline module {module}"


def module_name(relative: Path) -> str:
    """``pipeline/sql/catalog.py`` -> ``pipeline.sql.catalog`` (packages without __init__)."""
    parts = list(relative.with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imported(tree: ast.AST, module: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, dotted module) of every import in ``tree``; ``from pkg import name`` counts as
    ``pkg.name`` when ``pkg`` is ``pipeline`` (whose names are the stages themselves)."""
    package = module if is_package else module.rpartition(".")[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, *([base] if base else [])])
            if base == "pipeline":
                found += [(node.lineno, f"pipeline.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, base))
        elif isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in ("import_module", "set_forkserver_preload"):
                for arg in node.args:
                    items = arg.elts if isinstance(arg, ast.List | ast.Tuple) else [arg]
                    found += [
                        (node.lineno, item.value)
                        for item in items
                        if isinstance(item, ast.Constant) and isinstance(item.value, str)
                    ]
    return found


def module_exists(module: str) -> bool:
    """A dotted name of the project names a file or package (``simulators.common``, moved to
    ``eventlog.identity``, does not)."""
    path = ROOT.joinpath(*module.split("."))
    return path.with_suffix(".py").is_file() or path.is_dir()


def violations(label: str, source: str, module: str, is_package: bool = False) -> list[str]:
    """``label:line: ...`` for every import of ``source`` (module ``module``) against the
    flow."""
    stage = stage_of(module)
    assert stage in ALLOWED, f"{label}: no stage for module {module}"
    out = []
    for line, target in _imported(ast.parse(source), module, is_package):
        target_stage = stage_of(target)
        if target_stage is None:
            continue
        if target_stage not in ALLOWED:
            out.append(f"{label}:{line}: imports {target} ({target_stage})")
        elif not module_exists(target):
            out.append(f"{label}:{line}: imports {target}, which is no module of the tree")
        elif target_stage != stage and target_stage not in ALLOWED[stage]:
            out.append(f"{label}:{line}: {stage} imports {target} (stage {target_stage})")
    return out


def project_files() -> list[Path]:
    files: list[Path] = []
    for name in SCANNED:
        path = ROOT / name
        files += [path] if path.is_file() else sorted(path.rglob("*.py"))
    return files


def check_tree() -> list[str]:
    out = []
    for path in project_files():
        relative = path.relative_to(ROOT)
        out += violations(
            relative.as_posix(),
            path.read_text(encoding="utf-8"),
            module_name(relative),
            is_package=path.name == "__init__.py",
        )
    return out


def test_the_tree_follows_the_flow():
    assert len(project_files()) > 40  # the scan found the tree
    found = check_tree()
    assert not found, "imports against the flow:\n" + "\n".join(found)


def test_every_pipeline_module_belongs_to_a_stage():
    """A module added at pipeline/ top level (other than errors) is a stage of its own."""
    loose = [
        p.name
        for p in (ROOT / "pipeline").glob("*.py")
        if p.name not in ("__init__.py", "errors.py")
    ]
    assert loose == []
    for path in (ROOT / "pipeline").rglob("*.py"):
        stage = stage_of(module_name(path.relative_to(ROOT)))
        assert stage in ALLOWED, path


def test_only_the_run_stage_imports_simulators():
    importers = {s for s, allowed in ALLOWED.items() if "simulators" in allowed}
    assert importers == {"run", "benchmarks"}
    assert "simulators" not in ALLOWED["cli"] and "simulators" not in ALLOWED["commands"]
    assert not ALLOWED["simulators"] & {"pipeline", "acclab", *PIPELINE_STAGES, "errors"}


@pytest.mark.parametrize(
    ("module", "source", "line", "words"),
    [
        ("pipeline.sql.bad", "import duckdb\nfrom pipeline.outputs import figures\n", 2,
         "sql imports pipeline.outputs"),
        ("pipeline.sql.bad", "def f():\n    from pipeline import outputs\n", 2,
         "sql imports pipeline.outputs"),
        ("pipeline.run.bad", "from pipeline.sql.catalog import open_catalog\n", 1,
         "run imports pipeline.sql.catalog"),
        ("pipeline.outputs.bad", "import simulators.micro\n", 1,
         "outputs imports simulators.micro"),
        ("pipeline.commands.bad", "from simulators.sumo import run\n", 1,
         "commands imports simulators.sumo"),
        ("cli", "\n\nfrom simulators.micro.config import MicroConfig\n", 3,
         "cli imports simulators.micro.config"),
        ("simulators.micro.bad", "from pipeline.errors import AcclabError\n", 1,
         "simulators imports pipeline.errors"),
        ("simulators.sumo.bad", "import acclab\n", 1, "simulators imports acclab"),
        ("eventlog.bad", "from simulators.micro import MicroConfig\n", 1,
         "eventlog imports simulators.micro"),
        ("pipeline.store.bad", "from . import x\nfrom ..analysis import tables\n", 2,
         "store imports pipeline.analysis"),
        ("pipeline.run.bad", "import importlib\nimportlib.import_module('pipeline.outputs')\n",
         2, "run imports pipeline.outputs"),
        ("pipeline.analysis.bad", "import pipeline.loose\n", 1, "unknown pipeline module"),
        ("simulators.sumo.bad", "from simulators.common import FrozenConfig\n", 1,
         "imports simulators.common, which is no module"),
    ],
)  # fmt: skip
def test_the_checker_fails_on_a_bad_module(module, source, line, words):
    found = violations("bad.py", source, module)
    assert len(found) == 1, found
    assert found[0].startswith(f"bad.py:{line}: ") and words in found[0]


@pytest.mark.parametrize(
    ("module", "source"),
    [
        ("pipeline.outputs.ok", "from pipeline.analysis import tables\nimport duckdb\n"),
        ("pipeline.run.ok", "import simulators.micro\nfrom pipeline.store import store\n"),
        ("pipeline.sql.ok", "from eventlog.schema import RUNS_SCHEMA\nfrom . import loader\n"),
        ("simulators.macro.ok", "from eventlog.identity import FrozenConfig\n"),
        ("cli", "from pipeline.run.engines import MicroConfig\nfrom pipeline import commands\n"),
    ],
)
def test_the_checker_passes_imports_along_the_flow(module, source):
    assert violations("ok.py", source, module) == []
