"""alcon: active loop closing as object-goal navigation (ALCON).

Public API for maps: :func:`read_ros_map`, :func:`write_ros_map` and :class:`RosMap` (SPEC §13).
They are imported lazily so that ``import alcon`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from alcon.errors import AlconError

if TYPE_CHECKING:
    from alcon.world.map_io import RosMap, read_ros_map, write_ros_map

__version__ = "0.1.0"

__all__ = ["AlconError", "RosMap", "__version__", "read_ros_map", "write_ros_map"]


def __getattr__(name: str) -> Any:
    if name in ("RosMap", "read_ros_map", "write_ros_map"):
        from alcon.world import map_io

        return getattr(map_io, name)
    raise AttributeError(f"module 'alcon' has no attribute {name!r}")
