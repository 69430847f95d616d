"""The LD-ALC task as Gymnasium environments (SPEC §13 "Gymnasium").

``import alcon`` calls :func:`register_envs` when gymnasium is installed. The ids name the env
by a string entry point, ``alcon.envs.ldalc:LdAlcEnv``, so registering imports neither the env
module nor the simulator; ``gymnasium.make`` imports them on first use.
"""

from __future__ import annotations

import importlib.util

ENV_ID: str = "alcon/LDALC-v0"
"""Procedural homes ``procedural:1000`` … ``procedural:1999``."""
APARTMENTS_ID: str = "alcon/LDALC-Apartments-v0"
"""The shared apartments, ``$ALCON_DATA_DIR/workspaces/apartments``."""
BUILDINGS_ID: str = "alcon/LDALC-Buildings-v0"
"""The shared building floors, ``$ALCON_DATA_DIR/workspaces/buildings``."""
ENTRY_POINT: str = "alcon.envs.ldalc:LdAlcEnv"
"""Where every id's env class lives."""

_KWARGS: dict[str, dict[str, str]] = {ENV_ID: {}, APARTMENTS_ID: {"subset": "apartments"}, BUILDINGS_ID: {"subset": "buildings"}}
ENV_IDS: tuple[str, ...] = tuple(_KWARGS)
"""Every registered id."""


def gymnasium_installed() -> bool:
    """Whether gymnasium can be imported, without importing it."""
    try:
        return importlib.util.find_spec("gymnasium") is not None
    except (ImportError, ValueError):
        return False


def register_envs() -> bool:
    """Register the LD-ALC ids with Gymnasium (idempotent); False when gymnasium is not installed."""
    if not gymnasium_installed():
        return False
    # The registration module, not the package: gymnasium < 1.0 calls this as a plugin while its
    # package is still being imported.
    from gymnasium.envs.registration import register, registry

    for env_id, kwargs in _KWARGS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=ENTRY_POINT, kwargs=dict(kwargs))
    return True
