"""Optional dependencies: importing a missing extra fails with an install hint."""

from __future__ import annotations

import importlib
from types import ModuleType

from alcon.errors import AlconError


class MissingExtra(AlconError, ImportError):
    """An optional dependency is not installed: an AlconError for the CLI, an ImportError for code
    that treats the feature as optional."""


def require(module: str, extra: str) -> ModuleType:
    """Import ``module`` or raise :class:`MissingExtra` telling which extra to install."""
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise MissingExtra(
            f"this feature needs the optional dependency '{module}' ({err}); "
            f"install it with: pip install 'alcon[{extra}]'"
        ) from None
