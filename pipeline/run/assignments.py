"""``FIELD=VALUE`` assignments: the one parser of ``--set`` (run, sweep, reproduce) and
``--var`` (analyze metric), and its inverse for the commands a study records.

Choices recorded here:

- The field is what precedes the first ``=``; everything after it is the value, so a
  value may hold ``=`` itself (``--set label=a=b`` sets ``label`` to ``"a=b"``).
- A value is read as JSON when it parses (numbers, ``true``/``false``, ``null``,
  ``[lists]``, ``{objects}``, ``"quoted text"``), else as the text typed (``gipps``); the
  config then validates it, so ``--set model=bogus`` is refused by the config in one line
  naming the field.
- A missing ``=`` or an empty field name is refused, and so is a field given twice (the
  last one would silently win): one line, exit 2 through the CLI.
- A field ``NAME.SUB`` sets one sub-field of a nested config field (``acc.tau_s=1.0``)
  and keeps the field's other defaults (:func:`nest_dotted`, applied by
  ``pipeline.run.runner.build_config`` to flags, ``--set`` and TOML alike).
- ``lists=True`` is the sweep's form ``FIELD=V1,V2,...``: the value is split at the
  commas outside brackets and quotes (``detectors_m=[0,50],[0]`` is two lists), each piece
  read as above, and an empty list of values is refused.
"""

from __future__ import annotations

import json
from typing import Any

from pydantic import BaseModel

from pipeline.errors import AcclabError


def parse_sets(
    items: list[str] | None, option: str = "--set", *, lists: bool = False
) -> dict[str, Any]:
    """``["FIELD=VALUE", ...]`` -> {field: value}; with ``lists``, {field: [values]}."""
    form = "FIELD=V1,V2,..." if lists else "FIELD=VALUE"
    values: dict[str, Any] = {}
    for item in items or []:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise AcclabError(f"{option} takes {form}, not {item!r}")
        if key in values:
            again = f"list every value once ({option} {key}=V1,V2,...)" if lists else "give it once"
            raise AcclabError(f"{option} {key} is given twice: {again}")
        if lists:
            pieces = split_values(raw)
            if not pieces:
                raise AcclabError(f"{option} takes {form}, not {item!r} (no value)")
            values[key] = [read_value(p) for p in pieces]
        else:
            values[key] = read_value(raw.strip())
    return values


def split_values(raw: str) -> list[str]:
    """``"a,[1,2],b"`` -> ``["a", "[1,2]", "b"]``: commas inside brackets, braces or
    double quotes belong to a value; empty pieces are dropped."""
    out: list[str] = []
    depth, quoted, cur = 0, False, ""
    for ch in raw:
        if ch == '"':
            quoted = not quoted
        elif not quoted and ch in "[{":
            depth += 1
        elif not quoted and ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0 and not quoted:
            out.append(cur)
            cur = ""
            continue
        cur += ch
    out.append(cur)
    return [t.strip() for t in out if t.strip()]


def read_value(token: str) -> Any:
    """JSON when ``token`` parses as JSON, else the text itself."""
    try:
        return json.loads(token)
    except json.JSONDecodeError:
        return token


def format_set(key: str, value: Any, option: str = "--set") -> str:
    """The ``--set KEY=VALUE`` that :func:`parse_sets` reads back as ``value`` (text that
    would read as JSON, such as ``"1"``, is quoted)."""
    if isinstance(value, str) and read_value(value) == value:
        text = value
    else:
        text = json.dumps(value, separators=(",", ":"))
    return f"{option} {key}={text}"


def nest_dotted(values: dict[str, Any], config_class: type[BaseModel]) -> dict[str, Any]:
    """``{"acc.tau_s": 1.0}`` -> ``{"acc": {"tau_s": 1.0, "g_min_m": <acc's default>}}``.

    A whole field given as a table of some of its sub-fields (``[acc]`` with ``tau_s = 0.5``
    in a TOML file, ``--set 'acc={"tau_s": 0.5}'``) is merged the same way.
    The sub-fields not given keep the field's default in ``config_class`` (not the nested
    model's own defaults, which may differ: ACC's g_min is 3 m where a bare vehicle class
    has none), or the values of a whole ``acc`` given beside them. One level deep; a dotted
    name whose head is no nested field is refused in one line.
    """
    out = {k: v for k, v in values.items() if "." not in k}
    for key, value in list(out.items()):  # a table of sub-fields (TOML ``[acc]``) merges too
        field = config_class.model_fields.get(key)
        if isinstance(value, dict) and field is not None and isinstance(field.default, BaseModel):
            out[key] = {**field.default.model_dump(), **value}
    for key, value in values.items():
        if "." not in key:
            continue
        head, _, sub = key.partition(".")
        field = config_class.model_fields.get(head)
        if field is None or not isinstance(field.default, BaseModel):
            raise AcclabError(f"{key}: {head!r} is not a config field with sub-fields")
        if sub not in type(field.default).model_fields:
            known = ", ".join(type(field.default).model_fields)
            raise AcclabError(f"{key}: {head} has no field {sub!r} (known: {known})")
        given = out.get(head)
        if isinstance(given, BaseModel):
            given = given.model_dump()
        merged = dict(field.default.model_dump() if given is None else given)
        merged[sub] = value
        out[head] = merged
    return out
