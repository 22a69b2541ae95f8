"""The stage layout: imports go one way, read from the source with ``ast``.

The flow is simulators -> eventlog <- pipeline.store <- pipeline.sql <- pipeline.analysis
<- pipeline.outputs, with pipeline.run (the only stage that imports ``simulators``) beside
SQL/analysis/outputs, above the store, pipeline.studies (the study definitions) above run
and analysis, and the CLI glue (pipeline.commands, cli.py, the ``acclab`` Python API) on
top. Benchmarks may import every stage and the simulators (several time a simulator's own
kernel, which no stage offers); the tests may import everything; ``queries`` holds SQL
files only.

What the checker reads, so that no import escapes it:

- **Every Python file of the repository**: every ``*.py`` under the root, in any folder that
  is not hidden or ``__pycache__`` (tracked or not). A top-level package or module that is
  not one of the stages of :data:`ALLOWED` is an error in itself, and so is an import of it:
  a new top-level package cannot relay an import the flow forbids.
- **Every import statement**, the lazy ones inside functions too; ``from A import b`` counts
  as an import of ``A.b`` when that is a module of the tree; relative imports are resolved
  against the file's package (one that climbs above the top level is an error).
- **Attribute chains** through a bound module: after ``import pipeline.errors``,
  ``pipeline.outputs.figures`` reaches a module the statement never named; it counts as an
  import of ``pipeline.outputs.figures``.
- **Dynamic imports**: ``__import__(...)``, ``importlib.import_module(...)`` and a forkserver
  preload with literal module names are imports of those names; with a computed name they
  are refused, except in the one place of :data:`DYNAMIC_IMPORT_PLACE`
  (``pipeline/run/runner.py``, ``Simulator.load``, which loads the simulators listed in
  ``SIMULATORS``; a test checks that list against the flow instead). Naming
  ``import_module`` or ``__import__`` other than in a call (an alias, ``getattr``, a value
  passed around) and the loaders that take a path or a computed name (``importlib.util``'s
  ``spec_from_file_location`` / ``module_from_spec``, ``runpy``) are refused everywhere.

Third-party and standard-library modules are not stages and are ignored; a project module
name that names no file (an import of a module that moved, such as ``simulators.common``,
now ``eventlog.identity``) is reported too.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

BELOW_OUTPUTS = {"analysis", "sql", "store", "eventlog", "errors"}
GLUE = {"commands", "studies", "run", "ingest", "outputs", *BELOW_OUTPUTS}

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
    # the study definitions: above run and analysis (they run batches, read tables), below
    # the CLI glue
    "studies": frozenset({"run", "analysis", "sql", "store", "eventlog", "errors"}),
    "commands": frozenset(GLUE),
    "cli": frozenset(GLUE),
    "acclab": frozenset({*GLUE, "cli"}),
    "benchmarks": frozenset({*GLUE, "cli", "acclab", "simulators"}),
    "queries": frozenset(),  # the SQL files' package: no code
}
ALLOWED["tests"] = frozenset(ALLOWED)  # every stage
PIPELINE_STAGES = ("store", "sql", "analysis", "outputs", "run", "ingest", "studies",
                   "commands")  # fmt: skip
TOP_LEVEL = frozenset({"eventlog", "simulators", "pipeline", "acclab", "benchmarks", "cli",
                       "queries", "tests"})  # fmt: skip

# The one place where a module name may be computed: (module, function qualname).
DYNAMIC_IMPORT_PLACE = ("pipeline.run.runner", "Simulator.load")
DYNAMIC = frozenset({"__import__", "import_module"})
LOADERS = frozenset({"spec_from_file_location", "module_from_spec", "spec_from_loader",
                     "SourceFileLoader", "run_module", "run_path", "load_module"})  # fmt: skip


@dataclass(frozen=True)
class Tree:
    """A source tree: its root and its top-level package and module names."""

    root: Path
    tops: frozenset[str] = field(default=frozenset())

    @classmethod
    def at(cls, root: Path) -> Tree:
        names = {p.relative_to(root).parts[0].removesuffix(".py") for p in python_files(root)}
        return cls(root, frozenset(names))

    def module_exists(self, module: str) -> bool:
        """A dotted name of the project names a file or package (``simulators.common``,
        moved to ``eventlog.identity``, does not)."""
        path = self.root.joinpath(*module.split("."))
        return path.with_suffix(".py").is_file() or path.is_dir()

    def is_project(self, module: str) -> bool:
        return module.split(".")[0] in self.tops | TOP_LEVEL


@cache
def _repository() -> Tree:
    return Tree.at(ROOT)


def python_files(root: Path) -> list[Path]:
    """Every ``*.py`` under ``root`` outside hidden folders and ``__pycache__``."""
    return sorted(
        p
        for p in root.rglob("*.py")
        if not any(
            part.startswith(".") or part == "__pycache__" for part in p.relative_to(root).parts[:-1]
        )
    )


def stage_of(module: str) -> str:
    """The stage of a dotted module name of the project (``unknown ...`` when none)."""
    parts = module.split(".")
    if parts[0] != "pipeline":
        return parts[0] if parts[0] in TOP_LEVEL else f"unknown top-level package {parts[0]}"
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


class _Reader(ast.NodeVisitor):
    """Collects (line, module) of every import of one file and (line, problem) of every
    dynamic import it refuses (see the module docstring)."""

    def __init__(self, module: str, is_package: bool, tree: Tree) -> None:
        self.module = module
        self.package = module if is_package else module.rpartition(".")[0]
        self.tree = tree
        self.imports: list[tuple[int, str]] = []
        self.problems: list[tuple[int, str]] = []
        self.bound: dict[str, str] = {}  # local name -> the project module it is bound to
        self.scope: list[str] = []
        self.called: set[int] = set()  # ids of the func nodes of calls
        self.inner: set[int] = set()  # ids of attributes inside a longer chain

    # -- scopes ---------------------------------------------------------------------------
    def _scoped(self, node: ast.AST, name: str) -> None:
        self.scope.append(name)
        self.generic_visit(node)
        self.scope.pop()

    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        self._scoped(node, node.name)

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        self._scoped(node, node.name)

    visit_AsyncFunctionDef = visit_FunctionDef  # type: ignore[assignment]

    # -- statements -----------------------------------------------------------------------
    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self.imports.append((node.lineno, alias.name))
            if alias.asname:
                self.bound[alias.asname] = alias.name
            else:
                root = alias.name.split(".")[0]
                self.bound[root] = root

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = node.module or ""
        if node.level:
            anchor = self.package.split(".") if self.package else []
            if node.level - 1 > len(anchor) or (node.level - 1 == len(anchor) and not base):
                self.problems.append((node.lineno, "a relative import above the top level"))
                return
            anchor = anchor[: len(anchor) - (node.level - 1)]
            base = ".".join([*anchor, *([base] if base else [])])
        for alias in node.names:
            if alias.name in DYNAMIC and alias.asname and alias.asname != alias.name:
                self.problems.append(
                    (node.lineno, f"imports {alias.name} as {alias.asname} (hides its calls)")
                )
            if alias.name in LOADERS:
                self.problems.append((node.lineno, f"imports the module loader {alias.name}"))
            full = f"{base}.{alias.name}" if base else alias.name
            if self.tree.is_project(full) and self.tree.module_exists(full):
                self.imports.append((node.lineno, full))
                self.bound[alias.asname or alias.name] = full
            else:
                self.imports.append((node.lineno, base))

    # -- dynamic imports ------------------------------------------------------------------
    def visit_Call(self, node: ast.Call) -> None:
        func = node.func
        self.called.add(id(func))
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
        if name in DYNAMIC:
            self._dynamic(node, name)
        elif name == "set_forkserver_preload":
            for arg in node.args:
                items = arg.elts if isinstance(arg, ast.List | ast.Tuple) else [arg]
                for item in items:
                    self._literal(node, item, name)
        elif name == "getattr" and any(
            isinstance(a, ast.Constant) and a.value in DYNAMIC | LOADERS for a in node.args
        ):
            self.problems.append((node.lineno, "getattr of an import function"))
        self.generic_visit(node)

    def _dynamic(self, node: ast.Call, name: str) -> None:
        if not node.args:
            self.problems.append((node.lineno, f"{name}() without a module name"))
            return
        self._literal(node, node.args[0], name)

    def _literal(self, node: ast.Call, arg: ast.expr, name: str) -> None:
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            if arg.value.startswith("."):
                self.problems.append((node.lineno, f"{name}() of a relative name"))
            else:
                self.imports.append((node.lineno, arg.value))
        elif (self.module, ".".join(self.scope)) != DYNAMIC_IMPORT_PLACE:
            self.problems.append(
                (node.lineno, f"{name}() of a computed module name (only in "
                 f"{DYNAMIC_IMPORT_PLACE[0]}.{DYNAMIC_IMPORT_PLACE[1]})")
            )  # fmt: skip

    # -- names ----------------------------------------------------------------------------
    def visit_Attribute(self, node: ast.Attribute) -> None:
        if isinstance(node.value, ast.Attribute):
            self.inner.add(id(node.value))
        self.generic_visit(node)
        if node.attr in LOADERS:
            self.problems.append((node.lineno, f"uses the module loader {node.attr}"))
        if id(node) in self.inner:
            return  # the outermost attribute of a chain reads the whole chain
        chain, inner = [node.attr], node.value
        while isinstance(inner, ast.Attribute):
            chain.append(inner.attr)
            inner = inner.value
        if isinstance(inner, ast.Name) and inner.id in self.bound:
            dotted = ".".join([self.bound[inner.id], *reversed(chain)])
            if self.tree.is_project(dotted):
                while dotted and not self.tree.module_exists(dotted):
                    dotted = dotted.rpartition(".")[0]
                if dotted and dotted != self.bound[inner.id]:
                    self.imports.append((node.lineno, dotted))

    def finish(self, tree: ast.AST) -> None:
        """Refuse import_module / __import__ named other than as a call's function."""
        for node in ast.walk(tree):
            name = (
                node.attr if isinstance(node, ast.Attribute)
                else node.id if isinstance(node, ast.Name) else None
            )  # fmt: skip
            if name in DYNAMIC and id(node) not in self.called:
                self.problems.append((node.lineno, f"{name} used other than in a call"))


def violations(
    label: str, source: str, module: str, is_package: bool = False, tree: Tree | None = None
) -> list[str]:
    """``label:line: ...`` for every import of ``source`` (module ``module``) against the
    flow, and for every dynamic import the checker refuses."""
    tree = tree or _repository()
    out = []
    stage = stage_of(module)
    if stage not in ALLOWED:
        out.append(f"{label}:1: {stage}: no stage for module {module}")
    parsed = ast.parse(source)
    reader = _Reader(module, is_package, tree)
    reader.visit(parsed)
    reader.finish(parsed)
    for line, target in reader.imports:
        if not tree.is_project(target):
            continue
        target_stage = stage_of(target)
        if target_stage not in ALLOWED:
            out.append(f"{label}:{line}: imports {target} ({target_stage})")
        elif not tree.module_exists(target):
            out.append(f"{label}:{line}: imports {target}, which is no module of the tree")
        elif stage in ALLOWED and target_stage != stage and target_stage not in ALLOWED[stage]:
            out.append(f"{label}:{line}: {stage} imports {target} (stage {target_stage})")
    out += [f"{label}:{line}: {problem}" for line, problem in reader.problems]
    return sorted(set(out), key=lambda s: (int(s.split(":")[1]), s))


def project_files(root: Path = ROOT) -> list[Path]:
    return python_files(root)


def check_tree(root: Path = ROOT) -> list[str]:
    tree = Tree.at(root)
    out = []
    for path in python_files(root):
        relative = path.relative_to(root)
        out += violations(
            relative.as_posix(),
            path.read_text(encoding="utf-8"),
            module_name(relative),
            is_package=path.name == "__init__.py",
            tree=tree,
        )
    return out


def test_the_tree_follows_the_flow():
    files = project_files()
    assert len(files) > 100  # the scan found the tree, tests included
    assert {f.relative_to(ROOT).parts[0] for f in files} >= {"pipeline", "tests", "cli.py"}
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
    importers = {s for s, allowed in ALLOWED.items() if "simulators" in allowed} - {"tests"}
    assert importers == {"run", "benchmarks"}
    assert "simulators" not in ALLOWED["cli"] and "simulators" not in ALLOWED["commands"]
    assert not ALLOWED["simulators"] & {"pipeline", "acclab", *PIPELINE_STAGES, "errors"}


def test_the_one_computed_import_loads_simulators_only():
    """The allowed place imports the modules of SIMULATORS: each is a simulators package of
    the tree, which its stage (run) may import."""
    from pipeline.run.runner import SIMULATORS

    module, qualname = DYNAMIC_IMPORT_PLACE
    source = (ROOT / (module.replace(".", "/") + ".py")).read_text()
    assert f"def {qualname.split('.')[-1]}(" in source and "import_module(self." in source
    tree = Tree.at(ROOT)
    for sim in SIMULATORS.values():
        assert stage_of(sim.module) == "simulators" and tree.module_exists(sim.module)
    assert "simulators" in ALLOWED[stage_of(module)]


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


# A tree with the stages' skeleton, for the bypasses that need more than one file.
SKELETON = {
    "pipeline/__init__.py": "",
    "pipeline/errors.py": "",
    "pipeline/store/__init__.py": "",
    "pipeline/store/store.py": "from pipeline.errors import X\n",
    "pipeline/outputs/__init__.py": "",
    "pipeline/outputs/figures.py": "",
    "pipeline/run/__init__.py": "",
    "pipeline/run/runner.py": (
        "import importlib\n\nclass Simulator:\n    def load(self):\n"
        "        return importlib.import_module(self.module)\n"
    ),
}


def test_the_skeleton_passes(tmp_path):
    _write(tmp_path, SKELETON)
    assert check_tree(tmp_path) == []


def test_a_new_top_level_package_cannot_relay_an_import(tmp_path):
    """Bypass 1: pipeline.store imports a new top-level package that imports
    pipeline.outputs: the package is an error and so is the import of it."""
    _write(tmp_path, {
        **SKELETON,
        "pipeline/store/store.py": "from bridge import figures\n",
        "bridge/__init__.py": "from pipeline.outputs import figures\n",
    })  # fmt: skip
    assert check_tree(tmp_path) == [
        "bridge/__init__.py:1: unknown top-level package bridge: no stage for module bridge",
        "pipeline/store/store.py:1: imports bridge (unknown top-level package bridge)",
    ]
    # a module at the top level is found as well
    _write(tmp_path, {"relay.py": "import pipeline.outputs.figures\n"})
    found = check_tree(tmp_path)
    assert "relay.py:1: unknown top-level package relay: no stage for module relay" in found


def test_a_computed_import_outside_the_allowed_place_fails(tmp_path):
    _write(tmp_path, {
        **SKELETON,
        "pipeline/run/runner.py": SKELETON["pipeline/run/runner.py"]
        + "\ndef other(name):\n    return importlib.import_module(name)\n",
    })  # fmt: skip
    assert check_tree(tmp_path) == [
        "pipeline/run/runner.py:8: import_module() of a computed module name (only in "
        "pipeline.run.runner.Simulator.load)"
    ]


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
        ("pipeline.store.bad", "from . import index\nfrom ..analysis import tables\n", 2,
         "store imports pipeline.analysis"),
        ("pipeline.store.bad", "from .. import outputs\n", 1, "store imports pipeline.outputs"),
        ("pipeline.store.bad", "from .... import x\n", 1, "relative import above the top"),
        ("pipeline.run.bad", "import importlib\nimportlib.import_module('pipeline.outputs')\n",
         2, "run imports pipeline.outputs"),
        # bypass 2: __import__ with a literal name is an import of that name ...
        ("pipeline.store.bad", '__import__("pipeline.outputs")\n', 1,
         "store imports pipeline.outputs"),
        # ... and with a computed one it is refused
        ("pipeline.store.bad", 'name = "pipeline." + "outputs"\n__import__(name)\n', 2,
         "__import__() of a computed module name"),
        ("pipeline.store.bad", "import builtins\nbuiltins.__import__(f'pipeline.{x}')\n", 2,
         "__import__() of a computed module name"),
        # bypass 3: import_module with a computed name
        ("pipeline.store.bad",
         "import importlib\nSTAGE = 'outputs'\nimportlib.import_module('pipeline.' + STAGE)\n",
         3, "import_module() of a computed module name"),
        ("pipeline.store.bad",
         "from importlib import import_module\ndef f(n):\n    return import_module(n)\n",
         3, "import_module() of a computed module name"),
        ("pipeline.store.bad", "from importlib import import_module as load\n", 1,
         "imports import_module as load"),
        ("pipeline.store.bad", "import importlib\nf = importlib.import_module\n", 2,
         "import_module used other than in a call"),
        ("pipeline.store.bad", "import importlib\ngetattr(importlib, 'import_module')\n", 2,
         "getattr of an import function"),
        ("pipeline.store.bad", "import importlib.util\nimportlib.util.spec_from_file_location"
         "('x', 'pipeline/outputs/figures.py')\n", 2, "module loader spec_from_file_location"),
        ("pipeline.store.bad", "import runpy\nrunpy.run_module('pipeline.outputs')\n", 2,
         "module loader run_module"),
        ("pipeline.store.bad", "import importlib\nimportlib.import_module('.x', 'pipeline')\n",
         2, "import_module() of a relative name"),
        ("pipeline.run.bad", "import multiprocessing as mp\n"
         "mp.get_context('forkserver').set_forkserver_preload([NAME])\n", 2,
         "set_forkserver_preload() of a computed module name"),
        # an attribute chain through a bound module reaches another stage
        ("pipeline.store.bad", "import pipeline.errors\npipeline.outputs.figures.plot()\n", 2,
         "store imports pipeline.outputs.figures"),
        ("pipeline.analysis.bad", "import pipeline.loose\n", 1, "unknown pipeline module"),
        ("simulators.sumo.bad", "from simulators.common import FrozenConfig\n", 1,
         "imports simulators.common, which is no module"),
        ("queries.bad", "from pipeline.sql import loader\n", 1, "queries imports pipeline.sql"),
    ],
)  # fmt: skip
def test_the_checker_fails_on_a_bad_module(module, source, line, words):
    found = violations("bad.py", source, module)
    assert len(found) == 1, found
    assert found[0].startswith(f"bad.py:{line}: ") and words in found[0], found


@pytest.mark.parametrize(
    ("module", "source"),
    [
        ("pipeline.outputs.ok", "from pipeline.analysis import tables\nimport duckdb\n"),
        ("pipeline.run.ok", "import simulators.micro\nfrom pipeline.store import store\n"),
        ("pipeline.sql.ok", "from eventlog.schema import RUNS_SCHEMA\nfrom . import loader\n"),
        ("simulators.macro.ok", "from eventlog.identity import FrozenConfig\n"),
        ("cli", "from pipeline.run.engines import MicroConfig\nfrom pipeline import commands\n"),
        ("pipeline.store.ok", "import pipeline.errors\npipeline.errors.AcclabError('x')\n"),
        ("pipeline.store.ok", "from importlib import import_module\nimport_module('json')\n"),
        ("pipeline.run.ok", "def f():\n    __import__('simulators.micro')\n"),
        ("tests.pipeline.run.test_ok", "import simulators.sumo\nfrom cli import app\n"),
    ],
)
def test_the_checker_passes_imports_along_the_flow(module, source):
    assert violations("ok.py", source, module) == []
