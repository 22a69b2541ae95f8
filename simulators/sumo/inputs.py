"""Which files an external scenario reads: for the batch identity and for the builders.

Independent of the config (it takes the scenario path and the signal setting), so that
:meth:`simulators.sumo.config.SumoConfig.input_files` can use it without an import circle.
"""

from __future__ import annotations

from pathlib import Path

from simulators.sumo import sumocfg_options
from simulators.sumo.errors import ScenarioError


def one_file(directory: Path, patterns: tuple[str, ...], what: str) -> Path:
    """The single file of ``directory`` matching one of ``patterns``; else ScenarioError."""
    found = sorted({p for pat in patterns for p in directory.glob(pat)})
    if len(found) != 1:
        names = ", ".join(p.name for p in found) or "none"
        raise ScenarioError(f"scenario {directory} needs exactly one {what} file, found {names}")
    return found[0]


def directory_files(directory: Path) -> tuple[Path, Path, Path]:
    """The network, flows and turn-ratio files of a scenario directory."""
    net_file = one_file(directory, ("*.net.xml",), "*.net.xml")
    flows_file = one_file(directory, ("*.flows.xml",), "*.flows.xml")
    turns_file = one_file(directory, ("*.turn.xml", "*.turns.xml"), "*.turn.xml")
    return net_file, flows_file, turns_file


def is_sumocfg_path(scenario: object) -> bool:
    """Whether a ``scenario`` setting names a SUMO ``.sumocfg`` file."""
    return scenario != "arterial" and str(scenario).endswith(".sumocfg")


def scenario_input_files(scenario: Path | str, signals: str = "fixed") -> list[Path]:
    """Every input file the scenario reads, for the batch identity.

    The generated arterial (``"arterial"``) reads none (it is a function of the config). A
    directory: its net, flows and turns files, ``actuated_signals_cfg.xml`` when
    ``signals`` is ``"actuated"``, and ``acclab.json`` when present. A ``.sumocfg``: the
    file, its net, route and additional files and the ``acclab.json`` sidecar when present
    (:func:`simulators.sumo.sumocfg_options.input_files`). Files that do not exist are left
    out (the scenario builder reports them); raises :class:`ScenarioError` when the
    directory layout is broken.
    """
    if scenario == "arterial":
        return []
    if is_sumocfg_path(scenario):
        return sumocfg_options.input_files(Path(scenario).expanduser())
    directory = Path(scenario).expanduser()
    if not directory.is_dir():
        raise ScenarioError(f"scenario directory not found: {directory}")
    files = list(directory_files(directory))
    if signals == "actuated" and (directory / "actuated_signals_cfg.xml").exists():
        files.append(directory / "actuated_signals_cfg.xml")
    if (directory / "acclab.json").exists():
        files.append(directory / "acclab.json")
    return [f.resolve() for f in files]
