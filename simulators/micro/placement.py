"""Where the equipped vehicles stand in the queue: one pattern string per replicate.

A pattern lists the queue head first: ``O`` ordinary, ``A`` ACC, ``C`` CACC.

- ``pattern``: the given string, tiled cyclically to ``n_vehicles`` (``"OC"`` is the
  interleaved queue of any length).
- ``random``: each vehicle equipped independently with probability ``share``, as in the
  authors' code (pipeline/errata.md); replicate r draws from ``numpy.random.default_rng([seed, r])``
  so a replicate's ordering does not depend on how many replicates the batch has.
- ``shuffle``: exactly ``round(share * n)`` equipped, at random positions.
- ``head`` / ``tail``: the ``round(share * n)`` equipped vehicles grouped at the head /
  at the tail of the queue.
- ``interleave``: equipped vehicles spread evenly: vehicle i (0-based) is equipped when
  ``floor((i + 1) * share) > floor(i * share)``; at share 0.5 the queue is ``OEOE...``.

Deterministic placements give the same pattern for every replicate.
"""

from __future__ import annotations

import math

import numpy as np

from simulators.micro.config import MicroConfig

_CODE = {"acc": "A", "cacc": "C"}


def patterns(config: MicroConfig) -> list[str]:
    """The queue of each replicate, head first."""
    n = config.n_vehicles
    code = _CODE[config.kind]
    out: list[str] = []
    for r in range(config.replicates):
        if config.placement == "pattern":
            assert config.pattern is not None
            reps = math.ceil(n / len(config.pattern))
            out.append((config.pattern * reps)[:n])
            continue
        equipped = _equipped_mask(config, r)
        out.append("".join(code if e else "O" for e in equipped))
    return out


def _equipped_mask(config: MicroConfig, replicate: int) -> np.ndarray:
    n, share = config.n_vehicles, config.share
    n_equipped = round(share * n)
    if config.placement == "random":
        rng = np.random.default_rng([config.seed, replicate])
        return rng.random(n) < share
    if config.placement == "shuffle":
        rng = np.random.default_rng([config.seed, replicate])
        mask = np.zeros(n, dtype=bool)
        mask[rng.permutation(n)[:n_equipped]] = True
        return mask
    if config.placement == "head":
        return np.arange(n) < n_equipped
    if config.placement == "tail":
        return np.arange(n) >= n - n_equipped
    if config.placement == "interleave":
        i = np.arange(n)
        # small epsilon so that share * i exactly on an integer is not lost to rounding
        return np.floor((i + 1) * share + 1e-9) > np.floor(i * share + 1e-9)
    raise ValueError(f"unknown placement {config.placement!r}")


def summarize(pattern: str) -> tuple[str | None, float]:
    """(kind, share) of a pattern: kind is acc, cacc, mixed, or None with no equipped."""
    n_acc, n_cacc = pattern.count("A"), pattern.count("C")
    share = (n_acc + n_cacc) / len(pattern)
    if n_acc and n_cacc:
        return "mixed", share
    if n_acc:
        return "acc", share
    if n_cacc:
        return "cacc", share
    return None, share
