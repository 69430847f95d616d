"""alcon: active loop closing as object-goal navigation (ALCON).

Public API for maps: :func:`read_ros_map`, :func:`write_ros_map` and :class:`RosMap` (SPEC §13).
"""

from __future__ import annotations

from alcon.errors import AlconError
from alcon.world.map_io import RosMap, read_ros_map, write_ros_map

__version__ = "0.1.0"

__all__ = ["AlconError", "RosMap", "__version__", "read_ros_map", "write_ros_map"]
