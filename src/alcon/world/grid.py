"""Occupancy grid geometry: cell values and the world <-> cell transforms.

Frame convention [ours]: arrays are indexed ``[row, col]`` with **row 0 at the minimum y**
(the ROS ``nav_msgs/OccupancyGrid`` order), so ``row = floor((y - origin_y) / resolution_m)``
and ``col = floor((x - origin_x) / resolution_m)``. Image files (row 0 = max y) are flipped
only at the file boundary, in :mod:`alcon.world.map_io`. Cell indices are ``(row, col)``
pairs; world points are ``(x, y)`` pairs in metres. ``world_to_cell`` and ``cell_to_world``
are the only conversions between them (SPEC §2); ``world_to_float_cell`` is the continuous form
of ``world_to_cell`` (cell centres at integers), which ``cell_to_world`` inverts. Headings are
radians from +x toward +y (:func:`heading_rad`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FREE: int = 0
OCCUPIED: int = 1
UNKNOWN: int = 2

RESOLUTION_M: float = 0.1
"""Default cell size (SPEC §2, the paper's 0.1 m score-map cells)."""


@dataclass(frozen=True)
class GridFrame:
    """Where a grid sits in the world."""

    shape: tuple[int, int]
    """(rows, cols) of the grid."""
    resolution_m: float = RESOLUTION_M
    """Edge length of one square cell in metres."""
    origin_xy: tuple[float, float] = (0.0, 0.0)
    """World position (m) of the lower-left corner of cell (0, 0)."""

    def world_to_cell(self, world_xy: ArrayLike) -> NDArray[np.int64]:
        """Cell ``(row, col)`` containing each world point ``(x, y)``; shape ``(..., 2)``."""
        xy = np.asarray(world_xy, dtype=float)
        col = np.floor((xy[..., 0] - self.origin_xy[0]) / self.resolution_m)
        row = np.floor((xy[..., 1] - self.origin_xy[1]) / self.resolution_m)
        return np.stack([row, col], axis=-1).astype(np.int64)

    def world_to_float_cell(self, world_xy: ArrayLike) -> NDArray[np.float64]:
        """Continuous ``(row, col)`` of each world point, cell centres at integers; shape ``(..., 2)``."""
        xy = np.asarray(world_xy, dtype=float)
        col = (xy[..., 0] - self.origin_xy[0]) / self.resolution_m - 0.5
        row = (xy[..., 1] - self.origin_xy[1]) / self.resolution_m - 0.5
        return np.stack([row, col], axis=-1)

    def cell_to_world(self, cell: ArrayLike) -> NDArray[np.float64]:
        """World ``(x, y)`` of each cell centre ``(row, col)`` (integer or continuous); shape ``(..., 2)``."""
        rc = np.asarray(cell, dtype=float)
        x = self.origin_xy[0] + (rc[..., 1] + 0.5) * self.resolution_m
        y = self.origin_xy[1] + (rc[..., 0] + 0.5) * self.resolution_m
        return np.stack([x, y], axis=-1)

    def contains(self, cell: ArrayLike) -> NDArray[np.bool_]:
        """Whether each ``(row, col)`` lies inside the grid."""
        rc = np.asarray(cell)
        return (
            (rc[..., 0] >= 0)
            & (rc[..., 0] < self.shape[0])
            & (rc[..., 1] >= 0)
            & (rc[..., 1] < self.shape[1])
        )

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) of the grid in metres."""
        return self.shape[1] * self.resolution_m, self.shape[0] * self.resolution_m


@dataclass(frozen=True, eq=False)
class Grid:
    """A trinary occupancy grid: ``cells`` holds FREE, OCCUPIED or UNKNOWN (uint8)."""

    cells: NDArray[np.uint8]
    """(rows, cols) cell values; row 0 is the minimum y."""
    frame: GridFrame
    """Placement of the grid in the world."""

    @classmethod
    def from_cells(
        cls,
        cells: ArrayLike,
        resolution_m: float = RESOLUTION_M,
        origin_xy: tuple[float, float] = (0.0, 0.0),
    ) -> Grid:
        arr = np.ascontiguousarray(cells, dtype=np.uint8)
        if arr.ndim != 2:
            raise ValueError(f"grid cells must be 2-D, got shape {arr.shape}")
        return cls(arr, GridFrame(arr.shape, float(resolution_m), (float(origin_xy[0]), float(origin_xy[1]))))

    @property
    def shape(self) -> tuple[int, int]:
        return self.frame.shape

    @property
    def resolution_m(self) -> float:
        return self.frame.resolution_m

    def world_to_cell(self, world_xy: ArrayLike) -> NDArray[np.int64]:
        return self.frame.world_to_cell(world_xy)

    def cell_to_world(self, cell: ArrayLike) -> NDArray[np.float64]:
        return self.frame.cell_to_world(cell)

    def world_to_float_cell(self, world_xy: ArrayLike) -> NDArray[np.float64]:
        return self.frame.world_to_float_cell(world_xy)

    @property
    def free(self) -> NDArray[np.bool_]:
        return np.equal(self.cells, FREE)

    @property
    def occupied(self) -> NDArray[np.bool_]:
        return np.equal(self.cells, OCCUPIED)

    @property
    def unknown(self) -> NDArray[np.bool_]:
        return np.equal(self.cells, UNKNOWN)


def heading_rad(from_xy: ArrayLike, to_xy: ArrayLike) -> float:
    """The heading (rad) from one world point toward another: where a robot standing at
    ``from_xy`` faces to look at ``to_xy`` (SPEC §3, on arrival)."""
    a, b = np.asarray(from_xy, dtype=float), np.asarray(to_xy, dtype=float)
    return float(np.arctan2(b[1] - a[1], b[0] - a[0]))


class KnownBox:
    """The bounding box of every cell of a grid known so far; it never shrinks. Its window is the
    part of the grid planners work in (:attr:`Observation.window <alcon.sim.observation.Observation.window>`):
    the simulator's internal map and the waypoint module's planning grid keep it alike."""

    def __init__(self, shape: tuple[int, int]):
        self.shape = (int(shape[0]), int(shape[1]))
        """(rows, cols) of the grid."""
        self._box: tuple[int, int, int, int] | None = None  # r0, r1, c0, c1, all inclusive

    def add(self, rows: ArrayLike, cols: ArrayLike) -> None:
        """Grow the box by cells that became known (their row and column indices)."""
        r, c = np.asarray(rows), np.asarray(cols)
        if r.size == 0:
            return
        r0, r1, c0, c1 = int(r.min()), int(r.max()), int(c.min()), int(c.max())
        b = self._box
        self._box = (r0, r1, c0, c1) if b is None else (min(b[0], r0), max(b[1], r1), min(b[2], c0), max(b[3], c1))

    def add_block(self, known: NDArray[np.bool_], corner: tuple[int, int]) -> None:
        """Grow the box by the known cells of a block whose cell (0, 0) is the grid's ``corner``."""
        rows = np.flatnonzero(known.any(axis=1))
        if len(rows):
            cols = np.flatnonzero(known.any(axis=0))
            self.add(rows[[0, -1]] + corner[0], cols[[0, -1]] + corner[1])

    def window(self, margin: int = 2) -> tuple[slice, slice]:
        """Row and column slices of the box plus ``margin`` cells, clipped to the grid; empty
        slices while nothing is known."""
        if self._box is None:
            return slice(0, 0), slice(0, 0)
        r0, r1, c0, c1 = self._box
        rows, cols = self.shape
        return slice(max(0, r0 - margin), min(rows, r1 + margin + 1)), slice(max(0, c0 - margin), min(cols, c1 + margin + 1))
