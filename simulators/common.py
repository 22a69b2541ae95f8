"""Pieces every simulator shares: the frozen config base and deterministic run ids."""

from __future__ import annotations

import hashlib
import json
from typing import Any

from pydantic import BaseModel, ConfigDict


class FrozenConfig(BaseModel):
    """Base of every simulator config: immutable, unknown keys rejected, validated."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)

    def canonical_json(self) -> str:
        """The config as sorted, compact JSON: equal configs give equal strings."""
        return json.dumps(self.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))

    def digest(self) -> str:
        """12 hex digits of the SHA-256 of the canonical JSON."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()[:12]


def run_id_for(simulator: str, digest: str, replicate: int) -> str:
    """Deterministic run id: same config and replicate, same id (``micro-3f9a...-r007``)."""
    return f"{simulator}-{digest}-r{replicate:03d}"


def dump_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))
