"""What the robot has seen, and from where, derived from its own poses (SPEC §3, §14).

A robot stack knows its internal map, the poses at which its camera took views, and its camera
model; it does not know which cells the simulator's sensor returned. So both the simulator's
:class:`~alcon.sim.observation.Observation` and :class:`alcon.WaypointPlanner` derive the robot's
record from those alone, with this one :class:`ViewRecord`, and agree by construction:

* **visited cells**: the cell of every view pose, in first-visit order;
* **view distances**: for each cell, the shortest distance from which a view has seen it. A
  view "has seen" a cell when the camera model (:class:`~alcon.sim.robot.RobotModel`'s sensor
  model, any :class:`~alcon.sim.sensing.SensorModel`, built on the internal map) sees it there and
  the map knows it. On the internal map only known obstacles block a ray (:data:`UNKNOWN_BLOCKS`);
  the robot's own cell never does.

[ours] Views are derived lazily (:class:`PendingViews`): when a planner reads the view distances,
the views taken since they were last read are derived against the internal map of that moment, so
what the map learned later (a wall seen from beyond) hides what a view could not have seen, and a
planner that never reads them (all but ``alcon+``) pays nothing.

This is a derivation, not the simulator's sensor: a known cell the sensor did not see because an
obstacle the map has not mapped yet stood in the way counts as seen. On the first 10 apartment
``nf`` episodes of seed 3, every one of the 24 200 recorded cells had the sensor's own distance.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from alcon.sim.robot import RobotModel
from alcon.sim.sensing import SensorModel
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, GridFrame

UNKNOWN_BLOCKS: bool = False
"""Whether unknown cells of the internal map block the derived rays [ours]: no. Every cell the sensor
saw had a clear ray on the ground truth, so no known obstacle lies on it; with unknown cells
transparent the derivation never misses a cell the sensor saw, and it keeps only cells the map
knows. With unknown cells opaque it would miss cells whose ray passes a cell that no view of its
own reached (on the same 10 episodes: 99.4% of cells agreed with the sensor, against 100%)."""


VIEW_BLOCK_WIDTH: int = 128
"""Views are derived on a block of the map whose width is a multiple of this many cells."""


def opacity(cells: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """The internal map's opacity for the derived rays (see :data:`UNKNOWN_BLOCKS`)."""
    opaque: NDArray[np.bool_] = cells != FREE if UNKNOWN_BLOCKS else cells == OCCUPIED
    return opaque


def record_views(
    cells: NDArray[np.uint8], camera: SensorModel, resolution_m: float, views: list[tuple[tuple[int, int], float]],
    view_distance_m: NDArray[np.float64],
) -> None:
    """Lower ``view_distance_m`` (in place, same shape as ``cells``) by each view ``(cell, yaw_rad)``
    of ``camera`` on the internal map ``cells`` of ``resolution_m`` cells."""
    if not views:
        return
    # Only the block the rays can reach is read: the views' bounding box grown by the range,
    # its width rounded up to a multiple of VIEW_BLOCK_WIDTH so that few ray layouts are built.
    reach = int(math.floor(camera.range_m / resolution_m + 1e-9))
    at = np.array([cell for cell, _ in views], dtype=np.int64)
    n_rows, n_cols = cells.shape
    r0, r1 = max(int(at[:, 0].min()) - reach - 1, 0), min(int(at[:, 0].max()) + reach + 2, n_rows)
    c0, c1 = max(int(at[:, 1].min()) - reach - 1, 0), min(int(at[:, 1].max()) + reach + 2, n_cols)
    width = min(n_cols, -(-(c1 - c0) // VIEW_BLOCK_WIDTH) * VIEW_BLOCK_WIDTH)
    c0 = min(c0, n_cols - width)
    block = cells[r0:r1, c0 : c0 + width]
    distance_m = view_distance_m[r0:r1, c0 : c0 + width]  # a view: written in place
    opaque = opacity(block)
    frame = GridFrame(block.shape, resolution_m)  # the block's own frame: views are in cells
    sensor = camera.on_grid(opaque, frame)
    known = block != UNKNOWN
    for (r_full, c_full), yaw in views:
        r, c = r_full - r0, c_full - c0
        on = sensor
        if opaque[r, c]:
            # The robot's own cell never blocks its view: this view alone senses without it.
            clear = opaque.copy()
            clear[r, c] = False
            on = camera.on_grid(clear, frame)
        seen = on.sense((r, c), yaw).cells
        rows, cols = seen[:, 0], seen[:, 1]
        keep = known[rows, cols]
        rows, cols = rows[keep], cols[keep]
        distance_m[rows, cols] = np.minimum(distance_m[rows, cols], np.hypot(rows - r, cols - c) * resolution_m)


class PendingViews:
    """A :class:`ViewRecord` and the live internal map it is derived on: the record is brought up
    to date, against the map of that moment, when :meth:`array` is called (when a planner reads
    :attr:`Observation.view_distance_m <alcon.sim.observation.Observation.view_distance_m>`)."""

    def __init__(self, record: ViewRecord, cells: NDArray[np.uint8]):
        self.record = record
        self.cells = cells

    def array(self) -> NDArray[np.float64]:
        if self.record.pending:
            self.record.update(self.cells)
        return self.record.view_distance_m


class ViewRecord:
    """The robot's record of its views on one grid: pending views, visited cells, view distances."""

    def __init__(self, shape: tuple[int, int], resolution_m: float, robot: RobotModel = RobotModel()):
        self.camera: SensorModel = robot.fov
        """The robot's camera model, built on the internal map at each :meth:`update`."""
        self.resolution_m = float(resolution_m)
        """The grid's cell size."""
        self.view_distance_m = np.full(shape, np.inf)
        """Shortest distance (m) from which each cell has been seen; inf where never (a live array)."""
        self._visited: dict[tuple[int, int], None] = {}
        self._pending: list[tuple[tuple[int, int], float]] = []

    def add(self, cell: tuple[int, int], yaw_rad: float) -> None:
        """A view taken standing on ``cell`` facing ``yaw_rad``; derived at the next :meth:`update`."""
        cell = (int(cell[0]), int(cell[1]))
        self._visited.setdefault(cell, None)
        self._pending.append((cell, float(yaw_rad)))

    def visit(self, cell: tuple[int, int]) -> None:
        """A pose without a view: the cell is visited, nothing is seen."""
        self._visited.setdefault((int(cell[0]), int(cell[1])), None)

    @property
    def pending(self) -> int:
        """Views not derived yet."""
        return len(self._pending)

    def update(self, cells: NDArray[np.uint8]) -> None:
        """Derive the pending views on the internal map ``cells`` (:func:`record_views`)."""
        record_views(cells, self.camera, self.resolution_m, self._pending, self.view_distance_m)
        self._pending = []

    @property
    def visited_cells(self) -> NDArray[np.int64]:
        """``(n, 2)`` cells of the view poses, in first-visit order."""
        return np.array(list(self._visited), dtype=np.int64).reshape(-1, 2)

    def moved(self, shift: tuple[int, int], shape: tuple[int, int]) -> ViewRecord:
        """This record on a grid of ``shape`` whose cell ``(r, c)`` is this grid's ``(r - shift[0],
        c - shift[1])`` (a grown grid): same camera, shifted cells and distances."""
        out = ViewRecord.__new__(ViewRecord)
        out.camera, out.resolution_m = self.camera, self.resolution_m
        out.view_distance_m = np.full(shape, np.inf)
        h, w = self.view_distance_m.shape
        dr, dc = shift
        src = self.view_distance_m[max(0, -dr) : min(h, shape[0] - dr), max(0, -dc) : min(w, shape[1] - dc)]
        out.view_distance_m[max(0, dr) : max(0, dr) + src.shape[0], max(0, dc) : max(0, dc) + src.shape[1]] = src
        out._visited = {(r + dr, c + dc): None for r, c in self._visited}
        out._pending = [((r + dr, c + dc), yaw) for (r, c), yaw in self._pending]
        return out
