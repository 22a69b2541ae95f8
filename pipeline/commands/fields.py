"""The config fields of each simulator as ``--help`` lists them, read from the pydantic model.

``acclab run micro|macro|sumo`` take a few flags common to the three configs and every
other field through ``--set FIELD=VALUE``; their ``--help`` ends with this list, so that
no field is hidden: name (``acc.tau_s`` for a sub-field), type (a choice lists its values,
read with ``typing.get_args`` from the field's annotation: the config is the one home of
what it accepts), default and description. A field whose config gives no description gets
the short note below (the help the CLI's former per-field flags carried).
"""

from __future__ import annotations

import json
import types
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from pipeline.run.engines import config_class

# Notes for fields the configs leave undescribed: (simulator, field) -> description.
FIELD_NOTES: dict[tuple[str, str], str] = {
    ("micro", "seed"): "seed of the random orderings",
    ("micro", "iidm_free_exponent"): "delta1 (as printed) or delta2 (authors' later code)",
    ("micro", "head_leader_gap_m"): "free road: a virtual leader this far ahead, m",
    ("micro", "no_creep"): "forbid standing-behind-standing creeping",
    ("micro", "cah_enabled"): "CACC: blend with the constant-acceleration heuristic",
    ("micro", "cacc_coolness"): "CACC coolness c, 0-1",
    ("macro", "flux"): "supply_limited (authors' code) or paper (f = rho V)",
    ("macro", "gap_mode"): "mean_next (authors' code) or own (as printed)",
    ("macro", "convection"): "upwind (printed), downwind (authors' code) or none",
    ("macro", "iidm_close_exponent"): "too-close IIDM branch: one, or delta1 (authors' code)",
    ("macro", "red_light_leader"): "red light: blocking leader, or road (only f = 0)",
    ("macro", "detector_convention"): "a vehicle is counted by its front (default) or rear",
    ("sumo", "scenario"): "arterial, or a .sumocfg file or scenario directory (--scenario)",
    ("sumo", "share"): "share of equipped vehicles, 0-1",
    ("sumo", "kind"): "equipped kind",
    ("sumo", "platoon_links"): "base, extra, none, auto, or a comma-separated edge list",
    ("sumo", "seed"): "demand and equipped-vehicle seed",
    ("sumo", "duration_s"): "seconds of demand",
    ("sumo", "max_time_s"): "end of the simulation at the latest, s",
    ("sumo", "step_length_s"): "SUMO step, s",
    ("sumo", "record_every_s"): "seconds between step rows (0: no steps log)",
    ("sumo", "queue_every_s"): "seconds between queue events (0: none)",
    ("sumo", "manager_period_steps"): "steps between platoon-manager passes (10 = 1 s)",
    ("sumo", "join_range_m"): "platoon join range, m",
    ("sumo", "car_follow_model"): "SUMO car-following model of ordinary vehicles",
    ("sumo", "equipped_model"): "paper_idm (the paper's IDM taus) or SUMO's ACC/CACC models",
    ("sumo", "network"): "the authors' network, or repaired (docs/sumo.md)",
    ("sumo", "relay_braking_m_s2"): "platoon braking relay, m/s^2 (0 = off)",
    ("sumo", "demand_scale"): "demand scale (duarouter --scale)",
    ("sumo", "signals"): "fixed or actuated signal plans",
}


def type_text(annotation: Any) -> str:
    """``Literal['a', 'b']`` -> ``a|b``; ``float | None`` -> ``float|null``;
    ``tuple[float, ...]`` -> ``[float,...]``; a model -> its class name."""
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return "|".join(str(a) for a in typing.get_args(annotation))
    if origin in (typing.Union, types.UnionType):
        return "|".join(type_text(a) for a in typing.get_args(annotation))
    if origin is tuple:
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"[{type_text(args[0])},...]"
        return "[" + ",".join(type_text(a) for a in args) + "]"
    if annotation is type(None):
        return "null"
    if annotation is bool:
        return "true|false"
    if annotation is str:
        return "text"
    if isinstance(annotation, type) and issubclass(annotation, Path):
        return "path"
    return getattr(annotation, "__name__", str(annotation))


def default_text(value: Any) -> str:
    """A default as ``--set`` would spell it (JSON; a path as text)."""
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, str):
        return value
    return json.dumps(value, separators=(",", ":"))


def config_fields(simulator: str) -> list[tuple[str, str, str, str]]:
    """(name, type, default, description) of every field, sub-fields as ``head.sub``."""
    cls = config_class(simulator)
    rows: list[tuple[str, str, str, str]] = []
    for name, field in cls.model_fields.items():
        default = field.default
        if isinstance(default, BaseModel):
            for sub, sub_field in type(default).model_fields.items():
                rows.append((f"{name}.{sub}", type_text(sub_field.annotation),
                             default_text(getattr(default, sub)),
                             sub_field.description or ""))  # fmt: skip
            continue
        description = field.description or FIELD_NOTES.get((simulator, name), "")
        rows.append((name, type_text(field.annotation), default_text(default), description))
    return rows


def fields_help(simulator: str) -> str:
    """The field list under ``run <simulator> --help`` (rich markup, escaped)."""
    from rich.markup import escape

    rows = config_fields(simulator)
    width = min(max(len(r[0]) for r in rows), 22)
    lines = [
        "[bold]Config fields[/bold] (--set FIELD=VALUE, VALUE as JSON or text; "
        "FIELD.SUB for a sub-field; a TOML --config takes the same names):"
    ]
    for name, kind, default, description in rows:
        text = f"  {name:<{width}}  {kind} = {default}" + (
            f"  {description}" if description else ""
        )
        lines.append(escape(text))
    return "\n".join(lines)


def _choices_of(annotation: Any) -> tuple[str, ...]:
    """Every text value a ``Literal`` in ``annotation`` (or in a union member) allows."""
    if typing.get_origin(annotation) is typing.Literal:
        return tuple(a for a in typing.get_args(annotation) if isinstance(a, str))
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return tuple(c for a in typing.get_args(annotation) for c in _choices_of(a))
    return ()


def canonical_choices(simulator: str, values: dict[str, Any]) -> dict[str, Any]:
    """A choice given in any case (``GIPPS``, ``idm``) in its spelling in the config
    (``gipps``, ``IDM``), as the run commands' choice flags accepted it; anything else as
    given (the config refuses an unknown value in one line naming the field)."""
    fields = config_class(simulator).model_fields
    out = dict(values)
    for key, value in values.items():
        if key not in fields or not isinstance(value, str):
            continue
        matches = [c for c in _choices_of(fields[key].annotation) if c.lower() == value.lower()]
        if len(matches) == 1:
            out[key] = matches[0]
    return out
