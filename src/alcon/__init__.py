"""alcon: active loop closing as object-goal navigation (ALCON).

Public API for maps: :func:`read_ros_map`, :func:`write_ros_map` and :class:`RosMap` (SPEC §13).
The waypoint-planner module (SPEC §14): :class:`WaypointPlanner`, its :class:`WaypointConfig`, and
the :class:`Candidate`, :class:`ObjectDetection` and :class:`Waypoint` records it takes and gives.
They are imported lazily so that ``import alcon`` stays cheap.

When gymnasium is installed, ``import alcon`` also registers the LD-ALC Gymnasium ids
(``alcon/LDALC-v0`` and its siblings, :mod:`alcon.envs`) by string entry points: the env module is
imported by ``gymnasium.make``, not here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from alcon.envs import register_envs
from alcon.errors import AlconError

if TYPE_CHECKING:
    from alcon.planners.waypoint import Candidate, ObjectDetection, Waypoint, WaypointConfig, WaypointPlanner
    from alcon.world.map_io import RosMap, read_ros_map, write_ros_map

__version__ = "0.1.0"

register_envs()

__all__ = [
    "AlconError", "Candidate", "ObjectDetection", "RosMap", "Waypoint", "WaypointConfig", "WaypointPlanner", "__version__",
    "read_ros_map", "write_ros_map",
]

_WAYPOINT = ("Candidate", "ObjectDetection", "Waypoint", "WaypointConfig", "WaypointPlanner")


def __getattr__(name: str) -> Any:
    if name in ("RosMap", "read_ros_map", "write_ros_map"):
        from alcon.world import map_io

        return getattr(map_io, name)
    if name in _WAYPOINT:
        from alcon.planners import waypoint

        return getattr(waypoint, name)
    raise AttributeError(f"module 'alcon' has no attribute {name!r}")
