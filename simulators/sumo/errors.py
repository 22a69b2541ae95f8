"""Errors of the SUMO simulator."""

from __future__ import annotations


class ScenarioError(ValueError):
    """Bad scenario input (missing directory, broken network, unknown edge): one-line message.

    The CLI maps it to exit code 2.
    """
