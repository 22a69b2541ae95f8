"""Errors of the SUMO simulator."""

from __future__ import annotations


class ScenarioError(ValueError):
    """Bad scenario input (missing directory, broken network, unknown edge): one-line message.

    The CLI maps it to exit code 2.
    """


def tool_error(output: str) -> str:
    """The first ``Error:`` line of a SUMO tool's output (else its last line), one line."""
    lines = [ln.strip() for ln in output.strip().splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("Error")]
    return (errors or lines or ["no output"])[0 if errors else -1]
