"""What the robot has seen, and from where, derived from its own poses (SPEC §3, §14).

A robot stack knows its internal map, the poses at which its camera took views, and its camera
model; it does not know which cells the simulator's sensor returned. So both the simulator's
:class:`~alcon.sim.observation.Observation` and :class:`alcon.WaypointPlanner` derive the robot's
record from those alone, with this one :class:`ViewRecord`, and agree by construction:

* **visited cells**: the cell of every view pose, in first-visit order;
* **view distances**: for each cell, the shortest distance from which a view has seen it. A
  view "has seen" a cell when the camera model (:class:`~alcon.sim.robot.RobotModel`'s field of
  view, the rays of :class:`~alcon.sim.sensor.FovRays`) reaches it on the internal map and the map
  knows it. On the internal map only known obstacles block a ray (:data:`UNKNOWN_BLOCKS`); the
  robot's own cell never does.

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
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from alcon.sim.robot import RobotModel
from alcon.sim.sensor import FovRays, fov_rays, pad_opacity
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN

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


class BearingRays:
    """The camera's rays (:class:`~alcon.sim.sensor.FovRays`) sorted by bearing, the crossed cells
    and diagonal slips of their centre rays stored back to back as flat offsets into a padded grid
    of one width: the rays of a view are one or two runs of this order, and only the cells they
    cross are read. Exactly the rays of :meth:`FovRays.visible <alcon.sim.sensor.FovRays.visible>`,
    faster."""

    def __init__(self, rays: FovRays, width: int):
        self.rays = rays
        self.width = width
        order = np.argsort(rays.angles, kind="stable")
        self.order = order
        self.angles = rays.angles[order]

        def runs(table: NDArray[np.int16], counts: NDArray[np.int64], extra: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
            # Each ray's own entries, then ``extra`` entries of the robot's own cell (offset 0, never
            # opaque here), so that no ray's run is empty.
            flat = table[order, :, 0].astype(np.int64) * width + table[order, :, 1]
            n = counts[order] + extra
            keep = np.arange(flat.shape[1] + extra)[None, :] < n[:, None]
            padded = np.concatenate([flat, np.zeros((len(order), extra), np.int64)], axis=1)
            starts = np.zeros(len(order) + 1, dtype=np.int64)
            np.cumsum(n, out=starts[1:])
            return padded[keep], starts

        centre = rays.centre
        self.samples, self.sample_starts = runs(centre.samples, centre.sample_counts, 0)
        self.sides_a, self.side_starts = runs(centre.sides_a, centre.slip_counts, 1)
        self.sides_b, _ = runs(centre.sides_b, centre.slip_counts, 1)

    def _run(self, padded: NDArray[np.bool_], base: int, lo: int, hi: int) -> NDArray[np.bool_]:
        """Whether each ray ``lo .. hi - 1`` (in bearing order) is blocked from the padded cell at
        ``base`` of ``padded.ravel()``: its centre ray here, the opaque cells that one misses by
        :meth:`FovRays.retry_sides <alcon.sim.sensor.FovRays.retry_sides>`."""
        flat = padded.ravel()
        s0, s1 = self.sample_starts[lo], self.sample_starts[hi]
        through = np.logical_or.reduceat(flat[self.samples[s0:s1] + base], self.sample_starts[lo:hi] - s0)
        t0, t1 = self.side_starts[lo], self.side_starts[hi]
        slips = flat[self.sides_a[t0:t1] + base] & flat[self.sides_b[t0:t1] + base]
        between = np.logical_or.reduceat(slips, self.side_starts[lo:hi] - t0)
        return self.rays.retry_sides(padded, self.order[lo:hi], base, through | between)

    def visible(self, padded: NDArray[np.bool_], cell: tuple[int, int], yaw_rad: float) -> NDArray[np.int64]:
        """The rays (indices of :class:`FovRays`) seen from ``cell`` facing ``yaw_rad`` on ``padded``
        (``width`` wide), landing inside the map."""
        rays = self.rays
        half = math.radians(rays.config.fov_deg) / 2 + 1e-6  # a margin; the exact test follows
        centre = (yaw_rad + math.pi) % (2 * math.pi) - math.pi
        spans = [(max(centre - half, -math.pi), min(centre + half, math.pi))]
        if centre - half < -math.pi:
            spans.append((centre - half + 2 * math.pi, math.pi))
        if centre + half > math.pi:
            spans.append((-math.pi, centre + half - 2 * math.pi))
        p = rays.pad
        base = (int(cell[0]) + p) * self.width + int(cell[1]) + p
        found = []
        for a, b in spans:
            lo, hi = int(np.searchsorted(self.angles, a)), int(np.searchsorted(self.angles, b, side="right"))
            if hi > lo:
                found.append(self.order[lo:hi][~self._run(padded, base, lo, hi)])
        if not found:
            return np.zeros(0, dtype=np.int64)
        idx = np.unique(np.concatenate(found))
        idx = idx[rays.in_sector(yaw_rad, idx)]
        seen = rays.offsets[idx] + (int(cell[0]), int(cell[1]))
        rows, cols = padded.shape
        inside = (seen[:, 0] >= 0) & (seen[:, 0] < rows - 2 * p) & (seen[:, 1] >= 0) & (seen[:, 1] < cols - 2 * p)
        out: NDArray[np.int64] = idx[inside]
        return out


def record_views(
    cells: NDArray[np.uint8], rays: FovRays, views: list[tuple[tuple[int, int], float]], view_distance_m: NDArray[np.float64]
) -> None:
    """Lower ``view_distance_m`` (in place, same shape as ``cells``) by each view ``(cell, yaw_rad)``
    on the internal map ``cells``."""
    if not views:
        return
    # Only the block the rays can reach is read: the views' bounding box grown by the range,
    # its width rounded up to a multiple of VIEW_BLOCK_WIDTH so that few ray layouts are built.
    at = np.array([cell for cell, _ in views], dtype=np.int64)
    n_rows, n_cols = cells.shape
    r0, r1 = max(int(at[:, 0].min()) - rays.reach - 1, 0), min(int(at[:, 0].max()) + rays.reach + 2, n_rows)
    c0, c1 = max(int(at[:, 1].min()) - rays.reach - 1, 0), min(int(at[:, 1].max()) + rays.reach + 2, n_cols)
    width = min(n_cols, -(-(c1 - c0) // VIEW_BLOCK_WIDTH) * VIEW_BLOCK_WIDTH)
    c0 = min(c0, n_cols - width)
    block = cells[r0:r1, c0 : c0 + width]
    distance_m = view_distance_m[r0:r1, c0 : c0 + width]  # a view: written in place
    padded = pad_opacity(opacity(block), rays.pad)
    bearing = bearing_rays(rays, padded.shape[1])
    known = block != UNKNOWN
    p = rays.pad
    for (r_full, c_full), yaw in views:
        r, c = r_full - r0, c_full - c0
        was = bool(padded[r + p, c + p])
        padded[r + p, c + p] = False  # the robot's own cell never blocks its view
        idx = bearing.visible(padded, (r, c), yaw)
        padded[r + p, c + p] = was
        rows, cols = rays.offsets[idx, 0] + r, rays.offsets[idx, 1] + c
        keep = known[rows, cols]
        rows, cols = rows[keep], cols[keep]
        distance_m[rows, cols] = np.minimum(distance_m[rows, cols], rays.distance_m[idx[keep]])
        if known[r, c]:
            distance_m[r, c] = 0.0


@lru_cache(maxsize=16)
def bearing_rays(rays: FovRays, width: int) -> BearingRays:
    """:class:`BearingRays` of ``rays`` for grids ``width`` cells wide (padded), built once."""
    return BearingRays(rays, width)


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
        self.rays = fov_rays(float(resolution_m), robot.fov)
        """The camera model's rays at the grid's cell size."""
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
        record_views(cells, self.rays, self._pending, self.view_distance_m)
        self._pending = []

    @property
    def visited_cells(self) -> NDArray[np.int64]:
        """``(n, 2)`` cells of the view poses, in first-visit order."""
        return np.array(list(self._visited), dtype=np.int64).reshape(-1, 2)

    def moved(self, shift: tuple[int, int], shape: tuple[int, int]) -> ViewRecord:
        """This record on a grid of ``shape`` whose cell ``(r, c)`` is this grid's ``(r - shift[0],
        c - shift[1])`` (a grown grid): same rays, shifted cells and distances."""
        out = ViewRecord.__new__(ViewRecord)
        out.rays = self.rays
        out.view_distance_m = np.full(shape, np.inf)
        h, w = self.view_distance_m.shape
        dr, dc = shift
        src = self.view_distance_m[max(0, -dr) : min(h, shape[0] - dr), max(0, -dc) : min(w, shape[1] - dc)]
        out.view_distance_m[max(0, dr) : max(0, dr) + src.shape[0], max(0, dc) : max(0, dc) + src.shape[1]] = src
        out._visited = {(r + dr, c + dc): None for r, c in self._visited}
        out._pending = [((r + dr, c + dc), yaw) for (r, c), yaw in self._pending]
        return out
