"""Reading a ``.sumocfg`` file: the options acclab takes from it and the files it names.

This module only reads (SUMO normalises the file, see :func:`read_sumocfg`); building the
scenario from it is :mod:`simulators.sumo.sumocfg`. It does not depend on the config, so
that the config can take its defaults (``end``) and its identity (the input files) from it.
"""

from __future__ import annotations

import subprocess
import tempfile
import urllib.parse
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from simulators.sumo.binaries import binary
from simulators.sumo.errors import ScenarioError


@dataclass(frozen=True)
class SumocfgFiles:
    """What acclab takes from a ``.sumocfg`` (absolute paths, times in seconds)."""

    path: Path
    net_file: Path | None
    route_files: tuple[Path, ...]
    additional_files: tuple[Path, ...]
    begin_s: float
    end_s: float | None
    ignore_route_errors: bool


def first_error(output: str) -> str | None:
    """SUMO's first ``Error:`` line (without the prefix) with its indented continuation
    lines (`` In file ...``, `` At line/column ...``) joined, or None."""
    lines = output.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("Error:"):
            parts = [line.removeprefix("Error:").strip()]
            for more in lines[i + 1 :]:
                if not more.startswith((" ", "\t")) or not more.strip():
                    break
                parts.append(more.strip())
            text = " ".join(p for p in parts if p)
            if text:
                return text
    return None


def time_s(text: str) -> float:
    """A SUMO time value: seconds, or ``[[d:]h:]m:s``."""
    parts = [float(p) for p in text.strip().split(":")]
    total = 0.0
    for p, unit in zip(reversed(parts), (1.0, 60.0, 3600.0, 86400.0), strict=False):
        total += p * unit
    return total


def sumocfg_end_s(path: Path) -> float | None:
    """The ``end`` time of a ``.sumocfg`` (long or short option name), or None.

    Read with ElementTree only (no SUMO call), for the config's defaults; an unreadable file
    gives None (``build`` reports it)."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return None
    for el in root.iter():
        if el.tag in ("end", "e") and el.get("value"):
            try:
                return time_s(el.get("value", ""))
            except ValueError:
                return None
    return None


def run_tool(cmd: Sequence[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run a SUMO tool in ``cwd``, output captured, never raising on its exit code."""
    return subprocess.run(list(cmd), capture_output=True, text=True, check=False, cwd=cwd)


def read_sumocfg(path: Path, tmp_dir: Path) -> SumocfgFiles:
    """Normalise ``path`` with ``sumo -C`` and read the options acclab uses.

    Raises :class:`ScenarioError` with SUMO's first error line when SUMO cannot read it."""
    norm = tmp_dir / "normalised.sumocfg"
    proc = run_tool([binary("sumo"), "-c", str(path), "-C", str(norm)], tmp_dir)
    if proc.returncode != 0 or not norm.exists():
        line = first_error(proc.stderr + proc.stdout) or f"exit code {proc.returncode}"
        raise ScenarioError(f"SUMO cannot read {path.name}: {line}")
    options: dict[str, str] = {}
    for section in ET.parse(norm).getroot():
        for opt in section:
            options[opt.tag] = opt.get("value", "")

    def files(name: str) -> tuple[Path, ...]:
        value = options.get(name, "")
        return tuple(Path(urllib.parse.unquote(v.strip())) for v in value.split(",") if v.strip())

    net = files("net-file")
    return SumocfgFiles(
        path=path,
        net_file=net[0] if net else None,
        route_files=files("route-files"),
        additional_files=files("additional-files"),
        begin_s=time_s(options["begin"]) if options.get("begin") else 0.0,
        end_s=time_s(options["end"]) if options.get("end") else None,
        ignore_route_errors=options.get("ignore-route-errors", "false").lower() == "true",
    )


def meta_file(path: Path) -> Path | None:
    """The ``acclab.json`` sidecar of a ``.sumocfg``: ``<stem>.acclab.json``, else
    ``acclab.json`` in the same directory, else None."""
    stem = path.name.removesuffix(".sumocfg")
    for candidate in (path.with_name(f"{stem}.acclab.json"), path.with_name("acclab.json")):
        if candidate.is_file():
            return candidate
    return None


def input_files(path: Path) -> list[Path]:
    """Every file a ``.sumocfg`` scenario reads: the file, its net, route and additional
    files, and the ``acclab.json`` sidecar, in that order (absolute paths, existing files
    only; a file SUMO cannot read lists only itself)."""
    path = path.resolve()
    out = [path] if path.exists() else []
    with tempfile.TemporaryDirectory(prefix="acclab-sumocfg-") as tmp:
        try:
            files = read_sumocfg(path, Path(tmp))
        except ScenarioError:
            return out
    for f in (files.net_file, *files.route_files, *files.additional_files, meta_file(path)):
        if f is not None and f.exists() and f not in out:
            out.append(f)
    return out
