"""Occupancy maps as a robot stack hands them over, read and checked once (SPEC §13, §14).

A map follows ``nav_msgs/OccupancyGrid``: int8 cells, −1 unknown and 0..100 occupancy, row 0 = min
y, a cell size (m) and an unrotated origin. :func:`read_occupancy` takes it in any of three shapes:

* a :class:`~alcon.world.map_io.RosMap`, or any object with ``data`` (shape (height, width), or
  flat with ``width`` and ``height``), ``resolution`` and ``origin`` (x, y[, yaw]), and optionally
  ``occupied_thresh`` and ``free_thresh``. Its data may hold any int8 value: map_saver counts those
  outside 0..100 as unknown (a raw-mode map file can hold them);
* the message itself (it has ``info``): held to its type's definition, values −1..100 only. Its
  ``resolution`` is a float32 on the wire and is read as the decimal it was (:func:`float32_decimal`).

Either way one :class:`OccupancyMap` comes out, its frame placed, its cells classified by
map_saver's trinary rule (:func:`~alcon.world.map_io.trinary_masks`). The waypoint module and the
ROS layer (:func:`alcon.ros.messages.read_map`) read every map through it. Bad input raises one
:class:`~alcon.errors.AlconError` naming the map and the problem.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError, finite
from alcon.world.grid import GridFrame
from alcon.world.map_io import DEFAULT_FREE_THRESH, DEFAULT_OCCUPIED_THRESH, INT8_FIX, RosMap, trinary_cells, trinary_masks

ROTATION_TOLERANCE: float = 1e-9
"""A message's origin is unrotated when its unit quaternion's x, y and z are within this of 0."""

Block = tuple[tuple[int, int], tuple[int, int]]
"""Half-open (rows, cols) of a block of cells: ``((r0, r1), (c0, c1))``."""


def float32_decimal(value: float) -> float:
    """The value a ``float32`` message field carries, as the shortest decimal that gives that float32
    (0.1, not 0.10000000149), so a map's cells fall on the planning grid they were made on."""
    return float(str(np.float32(value)))


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """A validated occupancy map: its raw values and where they lie."""

    data: NDArray[np.int8]
    """(height, width) occupancy, row 0 = min y: −1 unknown, 0..100; other values count as unknown."""
    frame: GridFrame
    """Shape, cell size (m) and origin (m) of the cells."""
    occupied_thresh: float = DEFAULT_OCCUPIED_THRESH
    """Values at or above ``rint(100 occupied_thresh)`` are occupied (map_saver; ROS messages carry
    none: the shared maps' 0.65)."""
    free_thresh: float = DEFAULT_FREE_THRESH
    """Values at or below ``rint(100 free_thresh)`` are free (the shared maps' 0.196)."""

    def _values(self, block: Block | None) -> NDArray[np.int8]:
        if block is None:
            return self.data
        (r0, r1), (c0, c1) = block
        return self.data[r0:r1, c0:c1]

    def masks(self, block: Block | None = None) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Occupied and free cells of the map, or of a block of it (:func:`~alcon.world.map_io.trinary_masks`)."""
        return trinary_masks(self._values(block), self.occupied_thresh, self.free_thresh)

    def cells(self, block: Block | None = None) -> NDArray[np.uint8]:
        """FREE, OCCUPIED or UNKNOWN cells of the map, or of a block of it (:func:`~alcon.world.map_io.trinary_cells`)."""
        return trinary_cells(self._values(block), self.occupied_thresh, self.free_thresh)

    def contains_xy(self, x: float, y: float) -> bool:
        """Whether the point (m) lies on the map (its lower and left edges included)."""
        ox, oy = self.frame.origin_xy
        w, h = self.frame.size_m
        return ox <= x < ox + w and oy <= y < oy + h

    def rosmap(self) -> RosMap:
        """The map as a :class:`~alcon.world.map_io.RosMap` (trinary mode, yaw 0)."""
        ox, oy = self.frame.origin_xy
        return RosMap(self.data, self.frame.resolution_m, (ox, oy, 0.0),
                      occupied_thresh=self.occupied_thresh, free_thresh=self.free_thresh)


def _count(value: Any, what: str) -> int:
    try:
        return int(value)
    except (TypeError, ValueError):
        raise AlconError(f"{what} must be a whole number of cells, got {value!r}") from None


def _message_origin(origin: Any, what: str) -> tuple[float, float]:
    """The (x, y) of a message's origin pose, which must not be rotated (a zero quaternion is no rotation)."""
    p, q = origin.position, origin.orientation
    x, y = finite(p.x, f"the {what}'s origin x"), finite(p.y, f"the {what}'s origin y")
    quat = [finite(getattr(q, k, 1.0 if k == "w" else 0.0), f"the {what}'s origin orientation {k}") for k in "xyzw"]
    norm = math.sqrt(sum(v * v for v in quat))
    if norm >= 1e-9 and max(abs(v) for v in quat[:3]) / norm > ROTATION_TOLERANCE:
        angle = math.degrees(2.0 * math.acos(min(1.0, abs(quat[3]) / norm)))
        raise AlconError(f"the {what}'s origin is rotated (by {angle:.3g} deg); only an unrotated origin is supported")
    return x, y


def _field_origin(origin: Any, what: str) -> tuple[float, float]:
    """The (x, y) of an ``origin`` field (x, y) or (x, y, yaw), whose yaw must be 0."""
    try:
        values = tuple(origin)
    except TypeError:
        raise AlconError(f"the {what}'s origin must be (x, y, yaw), got {origin!r}") from None
    if len(values) not in (2, 3):
        raise AlconError(f"the {what}'s origin must be (x, y, yaw), got {origin!r}")
    x, y = finite(values[0], f"the {what}'s origin x"), finite(values[1], f"the {what}'s origin y")
    if len(values) == 3 and finite(values[2], f"the {what}'s origin yaw") != 0.0:
        raise AlconError(f"the {what}'s origin is rotated (yaw {float(values[2])} rad); only an unrotated origin is supported")
    return x, y


def read_occupancy(m: Any, what: str = "map") -> OccupancyMap:
    """The :class:`OccupancyMap` of a map in any of its shapes (module docstring), validated:
    resolution > 0 m, a finite, unrotated origin, integer data of width x height cells (not 0),
    and values −1..100 in a message, int8 otherwise. ``what`` names the map in errors."""
    if isinstance(m, (str, bytes, os.PathLike)):
        raise AlconError(f"the {what} is a path ({os.fsdecode(m)}), not an occupancy grid: read it with alcon.read_ros_map")
    info = getattr(m, "info", None)
    message = info is not None
    width: int | None
    height: int | None
    try:
        if info is not None:
            resolution = float32_decimal(finite(info.resolution, f"the {what}'s resolution"))
            width, height = _count(info.width, f"the {what}'s width"), _count(info.height, f"the {what}'s height")
            origin_xy = _message_origin(info.origin, what)
        else:
            resolution = finite(m.resolution, f"the {what}'s resolution")
            origin_xy = _field_origin(m.origin, what)
            w, h = getattr(m, "width", None), getattr(m, "height", None)
            width = None if w is None else _count(w, f"the {what}'s width")
            height = None if h is None else _count(h, f"the {what}'s height")
        raw = m.data
    except AttributeError as err:
        raise AlconError(f"the {what} is not an occupancy grid: it needs data, resolution and origin, "
                         f"as nav_msgs/OccupancyGrid has them ({err})") from None
    if resolution <= 0:
        raise AlconError(f"the {what}'s resolution must be > 0 m, got {resolution:g}")
    if width is not None and height is not None and (width <= 0 or height <= 0):
        raise AlconError(f"the {what} is empty ({width} x {height} cells)")
    data = np.frombuffer(raw, dtype=np.int8) if isinstance(raw, (bytes, bytearray, memoryview)) else np.asarray(raw)
    if data.dtype.kind not in "iub":
        raise AlconError(f"the {what}'s data must be integer occupancy (-1 unknown, 0..100), got {data.dtype}: {INT8_FIX}")
    if data.ndim == 1:
        if width is None or height is None:
            raise AlconError(f"the {what}'s data is flat: width and height are needed")
        if data.size != width * height:
            raise AlconError(f"the {what}'s data holds {data.size} cells, not width x height = {width} x {height} = {width * height}")
        data = data.reshape(height, width)
    elif data.ndim == 2:
        if width is not None and height is not None and (height, width) != data.shape:
            raise AlconError(f"the {what}'s data is {data.shape[1]} x {data.shape[0]} cells, not width x height = {width} x {height}")
    else:
        raise AlconError(f"the {what}'s data must be 2-D (height, width) or flat, got shape {data.shape}")
    if data.size == 0:
        raise AlconError(f"the {what} is empty ({data.shape[1]} x {data.shape[0]} cells)")
    lo, hi = int(data.min()), int(data.max())
    if message and (lo < -1 or hi > 100):
        raise AlconError(f"the {what}'s data must be -1 (unknown) or 0..100, found {lo}..{hi}")
    if lo < -128 or hi > 127:
        raise AlconError(f"the {what}'s data must fit int8 (-1 unknown, 0..100), found {lo}..{hi}")
    occupied = finite(getattr(m, "occupied_thresh", DEFAULT_OCCUPIED_THRESH), f"the {what}'s occupied_thresh")
    free = finite(getattr(m, "free_thresh", DEFAULT_FREE_THRESH), f"the {what}'s free_thresh")
    frame = GridFrame((int(data.shape[0]), int(data.shape[1])), resolution, origin_xy)
    return OccupancyMap(data.astype(np.int8, copy=False), frame, occupied, free)
