"""The one error type the CLI turns into a single line on stderr and exit code 2."""

from __future__ import annotations


class AcclabError(Exception):
    """A user-facing error: bad input, missing run, malformed SQL. One line, no traceback."""


def one_line(exc: BaseException) -> str:
    """A single-line message for any validation error (pydantic included)."""
    errors = getattr(exc, "errors", None)
    if callable(errors):
        try:
            items = errors()
        except Exception:  # not a pydantic error after all
            items = None
        if items:
            first = items[0]
            loc = ".".join(str(p) for p in first.get("loc", ()) if p != "__root__")
            msg = str(first.get("msg", exc)).removeprefix("Value error, ")
            more = f" (and {len(items) - 1} more)" if len(items) > 1 else ""
            return f"{loc}: {msg}{more}" if loc else f"{msg}{more}"
    return " ".join(str(exc).split())
