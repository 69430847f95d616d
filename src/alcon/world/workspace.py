"""The ground truth of one environment: grid, rooms and objects (SPEC §2)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from alcon.world.grid import Grid
from alcon.world.trajectory import Trajectory


@dataclass(frozen=True)
class Room:
    """A room of the workspace; its cells are where ``Workspace.room_ids == id``."""

    id: int
    """Room id, 1..N; 0 in ``room_ids`` means no room."""
    type: str
    """Lower-case English type with spaces, e.g. ``"living room"``."""


@dataclass(frozen=True)
class WorldObject:
    """An axis-aligned object box in the map frame."""

    id: int
    """Index of the object in ``Workspace.objects``."""
    label: str
    """Lower-case English label with spaces, e.g. ``"wash basin"``."""
    center_xy: tuple[float, float]
    """Box centre (m)."""
    size_xy: tuple[float, float]
    """Box extent (m) along x and y."""
    room: int | None = None
    """Id of the room it belongs to, if any."""
    solid: bool = True
    """Whether its footprint is an obstacle in the grid."""
    present: bool = True
    """False once a changed world removed it (SPEC §4.2): it keeps its id but owns no cells."""

    @property
    def bounds_xy(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the box in metres."""
        cx, cy = self.center_xy
        sx, sy = self.size_xy
        return cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2

    def distance_m(self, world_xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Euclidean distance from points ``(..., 2)`` to the box (0 inside)."""
        x0, y0, x1, y1 = self.bounds_xy
        p = np.asarray(world_xy, dtype=float)
        dx = np.maximum(np.maximum(x0 - p[..., 0], p[..., 0] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - p[..., 1], p[..., 1] - y1), 0.0)
        out: NDArray[np.float64] = np.hypot(dx, dy)
        return out

    def nearest_point(self, world_xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """The point of the box nearest each of ``world_xy`` (``(..., 2)``)."""
        x0, y0, x1, y1 = self.bounds_xy
        p = np.asarray(world_xy, dtype=float)
        return np.stack([np.clip(p[..., 0], x0, x1), np.clip(p[..., 1], y0, y1)], axis=-1)


@dataclass(frozen=True, eq=False)
class Workspace:
    """Ground-truth grid plus rooms and objects."""

    name: str
    """A path to the map YAML, or ``procedural:<seed>``."""
    grid: Grid
    """Ground-truth occupancy; solid objects are OCCUPIED."""
    rooms: tuple[Room, ...] = ()
    """Rooms, in id order."""
    room_ids: NDArray[np.int32] | None = None
    """Per-cell room id (0 = none), same shape as the grid, or None without rooms."""
    objects: tuple[WorldObject, ...] = ()
    """Objects, ``objects[i].id == i``."""
    source: str = ""
    """Provenance text."""
    meta: dict[str, object] = field(default_factory=dict)
    """Extra facts recorded with results (e.g. the furnish seed)."""
    trajectory: Trajectory | None = None
    """The route a log workspace was recorded along (SPEC §4.3); None for floor plans."""

    def room_type(self, room_id: int | None) -> str | None:
        if room_id is None or room_id < 1 or room_id > len(self.rooms):
            return None
        return self.rooms[room_id - 1].type

    def object_cells(self, obj: WorldObject) -> NDArray[np.int64]:
        """``(n, 2)`` cells whose centres lie in the object's box (at least the centre cell; none once removed)."""
        frame = self.grid.frame
        if not obj.present:
            return np.zeros((0, 2), np.int64)
        x0, y0, x1, y1 = obj.bounds_xy
        (r0, c0), (r1, c1) = frame.world_to_cell([[x0, y0], [x1, y1]])
        rows, cols = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
        cells = np.stack([rows.ravel(), cols.ravel()], axis=-1)
        centres = frame.cell_to_world(cells)
        inside = (
            (centres[:, 0] >= x0) & (centres[:, 0] <= x1) & (centres[:, 1] >= y0) & (centres[:, 1] <= y1)
        )
        cells = cells[inside & frame.contains(cells)]
        if len(cells) == 0:
            centre = frame.world_to_cell(np.asarray(obj.center_xy))
            cells = centre[None, :] if frame.contains(centre) else np.zeros((0, 2), np.int64)
        return cells

    def object_id_map(self) -> NDArray[np.int32]:
        """Per-cell object id (-1 = none); later objects overwrite earlier ones."""
        out = np.full(self.grid.shape, -1, dtype=np.int32)
        for obj in self.objects:
            cells = self.object_cells(obj)
            out[cells[:, 0], cells[:, 1]] = obj.id
        return out
