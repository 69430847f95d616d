"""Workspaces by name: a map YAML path, or ``procedural:<seed>`` for a generated home."""

from __future__ import annotations

import zlib
from functools import lru_cache
from pathlib import Path

import numpy as np

from alcon.errors import AlconError
from alcon.world.workspace import Workspace

PROCEDURAL_PREFIX = "procedural:"
"""The name of a generated home is this prefix and its seed, e.g. ``procedural:3``."""
DEFAULT_FURNISH_SEED: int = 0
"""The furnish seed of a run unless told otherwise (``--no-furnish`` turns furnishing off)."""


def procedural_names(count: int, first_seed: int = 0) -> list[str]:
    """Names of ``count`` procedural homes with consecutive seeds."""
    return [f"{PROCEDURAL_PREFIX}{first_seed + k}" for k in range(count)]


def furnish_rng(name: str, furnish_seed: int) -> np.random.Generator:
    """The furnishing stream of one map: depends on its file name only, not on the folder it is
    in or on its place in a list, so a copied map gets the same furniture."""
    return np.random.default_rng([furnish_seed, zlib.crc32(Path(name).name.encode())])


@lru_cache(maxsize=32)
def open_workspace(name: str, furnish_seed: int | None = DEFAULT_FURNISH_SEED) -> Workspace:
    """Load or generate the workspace ``name``; real maps are furnished unless ``furnish_seed`` is None.

    Procedural homes are furnished by the generator itself, log workspaces when they were written
    (their sidecar says ``"furnished": true``, :mod:`alcon.world.log_workspace`).
    """
    if name.startswith(PROCEDURAL_PREFIX):
        from alcon.world.generator import generate_home

        try:
            seed = int(name[len(PROCEDURAL_PREFIX) :])
        except ValueError:
            raise AlconError(f"bad procedural workspace name '{name}' (want procedural:<int>)") from None
        return generate_home(seed)
    from alcon.world.loader import load_workspace

    ws = load_workspace(name)
    if furnish_seed is None or ws.meta.get("furnished") is True:
        return ws
    from alcon.world.furnish import furnish

    return furnish(ws, furnish_rng(name, furnish_seed))
