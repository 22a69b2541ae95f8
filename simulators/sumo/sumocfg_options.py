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
from dataclasses import dataclass, field
from pathlib import Path

from simulators.sumo.binaries import binary
from simulators.sumo.errors import ScenarioError

# The file-list options acclab reads from the file itself, with their short names.
FILE_OPTIONS = {"net-file": "n", "route-files": "r", "additional-files": "a"}


@dataclass(frozen=True)
class SumocfgFiles:
    """What acclab takes from a ``.sumocfg`` (absolute paths, times in seconds).

    ``options`` is every option of the file as SUMO normalised it (long name -> value;
    ``sections`` gives each one's section), for the options acclab passes on to SUMO and
    duarouter (:mod:`simulators.sumo.sumocfg`)."""

    path: Path
    net_file: Path | None
    route_files: tuple[Path, ...]
    additional_files: tuple[Path, ...]
    begin_s: float
    end_s: float | None
    ignore_route_errors: bool
    options: dict[str, str] = field(default_factory=dict)
    sections: dict[str, str] = field(default_factory=dict)

    @property
    def step_length_s(self) -> float | None:
        """The file's ``step-length`` (None: SUMO's default, 1 s)."""
        value = self.options.get("step-length")
        return time_s(value) if value else None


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


def sumocfg_times(path: Path) -> tuple[float, float | None]:
    """The ``begin`` (0 when absent) and ``end`` (None when absent) of a ``.sumocfg``, long
    or short option names (the last one given wins, as in SUMO).

    Read with ElementTree only (no SUMO call), for the config's defaults; an unreadable file
    gives (0, None) (``build`` reports it)."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return 0.0, None
    found: dict[str, str] = {}
    for el in root.iter():
        name = {"b": "begin", "e": "end"}.get(el.tag, el.tag)
        if name in ("begin", "end") and el.get("value"):
            found[name] = el.get("value", "")
    try:
        begin_s = time_s(found["begin"]) if "begin" in found else 0.0
        end_s = time_s(found["end"]) if "end" in found else None
    except ValueError:
        return 0.0, None
    return begin_s, end_s


def sumocfg_end_s(path: Path) -> float | None:
    """The ``end`` time of a ``.sumocfg`` (see :func:`sumocfg_times`), or None."""
    return sumocfg_times(path)[1]


def file_list(value: str, base_dir: Path) -> tuple[Path, ...]:
    """A file-list option as SUMO reads it: split at commas, each item stripped of blanks
    and URL-decoded (``%20`` is a space), relative items taken from ``base_dir`` (the
    ``.sumocfg``'s directory)."""
    out = []
    for item in value.split(","):
        name = urllib.parse.unquote(item.strip())
        if name:
            out.append((base_dir / name).resolve() if not Path(name).is_absolute() else Path(name))
    return tuple(out)


def _raw_file_options(path: Path) -> dict[str, str]:
    """The file-list options as written in the file (long or short names), last one wins."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return {}
    short = {v: k for k, v in FILE_OPTIONS.items()}
    found: dict[str, str] = {}
    for el in root.iter():
        name = short.get(el.tag, el.tag)
        if name in FILE_OPTIONS and "value" in el.attrib:
            found[name] = el.get("value", "")
    return found


def run_tool(cmd: Sequence[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run a SUMO tool in ``cwd``, output captured, never raising on its exit code."""
    return subprocess.run(list(cmd), capture_output=True, text=True, check=False, cwd=cwd)


def read_sumocfg(path: Path, tmp_dir: Path) -> SumocfgFiles:
    """Read ``path`` through SUMO's own option parsing (``sumo -c path -C <tmp>``: every
    option under its long name, the file's errors reported as SUMO reports them).

    The file lists (net, routes, additional files) are read from the file itself the way
    SUMO reads them (:func:`file_list`: blanks after commas, ``%20``, paths relative to
    the file), because SUMO's saved copy keeps the blanks inside the rewritten paths.
    Raises :class:`ScenarioError` with SUMO's first error line when SUMO cannot read it."""
    norm = tmp_dir / "normalised.sumocfg"
    proc = run_tool([binary("sumo"), "-c", str(path), "-C", str(norm)], tmp_dir)
    if proc.returncode != 0 or not norm.exists():
        line = first_error(proc.stderr + proc.stdout) or f"exit code {proc.returncode}"
        raise ScenarioError(f"SUMO cannot read {path.name}: {line}")
    options: dict[str, str] = {}
    sections: dict[str, str] = {}
    for section in ET.parse(norm).getroot():
        for opt in section:
            options[opt.tag] = opt.get("value", "")
            sections[opt.tag] = section.tag
    raw = _raw_file_options(path)

    def files(name: str) -> tuple[Path, ...]:
        if name in raw:
            return file_list(raw[name], path.parent)
        value = urllib.parse.unquote(options.get(name, ""))  # e.g. from an included file
        return tuple(Path(v.strip()) for v in value.split(",") if v.strip())

    net = files("net-file")
    return SumocfgFiles(
        path=path,
        net_file=net[0] if net else None,
        route_files=files("route-files"),
        additional_files=files("additional-files"),
        begin_s=time_s(options["begin"]) if options.get("begin") else 0.0,
        end_s=time_s(options["end"]) if options.get("end") else None,
        ignore_route_errors=options.get("ignore-route-errors", "false").lower() == "true",
        options=options,
        sections=sections,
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
