"""The SUMO package's own structure: no import circle, no private name across modules."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[3] / "simulators" / "sumo"


def _imports() -> dict[str, set[tuple[str, str]]]:
    """{module: {(imported module, name)}} of the package's own imports (module-level or not)."""
    out: dict[str, set[tuple[str, str]]] = {}
    for path in sorted(PACKAGE.glob("*.py")):
        found: set[tuple[str, str]] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                "simulators.sumo"
            ):
                for alias in node.names:
                    if node.module == "simulators.sumo":
                        found.add((alias.name, ""))
                    else:
                        found.add((str(node.module).split(".")[2], alias.name))
        out[path.stem] = found
    return out


def test_no_import_circle() -> None:
    graph = {m: {d for d, _ in deps} - {m} for m, deps in _imports().items() if m != "__init__"}
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                cycles.append([*path[path.index(d) :], d] if d in path else [m, d])
            elif d not in state:
                visit(d, [*path, d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert cycles == []
    assert "sumocfg" in graph["build"] and "config" in graph["sumocfg"]  # the graph was read


def test_no_private_name_across_modules() -> None:
    private = sorted(
        f"{m} imports {d}.{n}"
        for m, deps in _imports().items()
        for d, n in deps
        if n.startswith("_") or (not n and d.startswith("_"))
    )
    assert private == []
    source = "\n".join(p.read_text() for p in PACKAGE.glob("*.py"))
    for module in (p.stem for p in PACKAGE.glob("*.py")):
        assert f"{module}._" not in source.replace(f"{module}.__", ""), module
