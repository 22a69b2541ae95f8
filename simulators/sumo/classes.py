"""Which vehicles are equipped: a per-vehicle draw from (seed, vehicle id)."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable

from simulators.sumo.scenario import Trip


def equipped_draw(seed: int, veh_id: str) -> float:
    """The vehicle's uniform draw in [0, 1): first 8 bytes of sha256("seed:veh_id")."""
    h = hashlib.sha256(f"{seed}:{veh_id}".encode()).digest()
    return int.from_bytes(h[:8], "big") / 2.0**64


def vehicle_classes(trips: Iterable[Trip], seed: int, share: float, kind: str) -> dict[str, str]:
    """Class of every vehicle: ``kind`` iff it may be equipped (:attr:`Trip.equippable`)
    and its draw is below ``share``, else ordinary."""
    return {
        tr.veh_id: (
            kind if tr.equippable and equipped_draw(seed, tr.veh_id) < share else "ordinary"
        )
        for tr in trips
    }
