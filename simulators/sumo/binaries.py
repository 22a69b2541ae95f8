"""Where SUMO's command-line tools are: the one home of the lookup (sumolib's rule:
``$SUMO_HOME/bin``, else the eclipse-sumo wheel, else ``PATH``)."""

from __future__ import annotations


def binary(name: str) -> str:
    """The path of the SUMO tool ``name`` (``sumo``, ``netconvert``, ``duarouter``, ...)."""
    import sumolib

    return sumolib.checkBinary(name)
