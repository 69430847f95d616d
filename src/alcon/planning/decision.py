"""The geometry a planner needs at one decision, computed once and shared (SPEC §6).

Everything is computed inside the known window of the internal map: the optimistic traversable
mask, one single-source geodesic field from the robot, and the frontier clusters. Cells given to
and returned from this object are in the full grid's index frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alcon.planning.frontiers import MIN_FRONTIER_SIZE_M, FrontierCluster, find_frontiers
from alcon.sim.observation import Observation
from alcon.sim.robot import RobotModel
from alcon.world.geodesic import GeodesicField, GridGraph
from alcon.world.grid import UNKNOWN, Grid
from alcon.world.traversability import traversable_mask

BLACKLIST_RADIUS_CELLS: float = 2.0
"""A frontier cluster within this many cells of an earlier subgoal is skipped (explore_lite)."""


@dataclass(frozen=True)
class Subgoal:
    """A planner's answer: where to go, and what to look at on arrival."""

    cell: tuple[int, int]
    """Target cell (full-grid index)."""
    look_at_xy: tuple[float, float] | None = None
    """Point to face on arrival; None faces the subgoal's unknown side."""

    @classmethod
    def at(cls, cell: ArrayLike, look_at_xy: tuple[float, float] | None = None) -> Subgoal:
        """A subgoal at an integer cell given as any 2-sequence (e.g. a numpy row)."""
        r, c = np.asarray(cell).reshape(2)
        return cls((int(r), int(c)), look_at_xy)


def _window_with(window: tuple[slice, slice], cell: tuple[int, int]) -> tuple[slice, slice]:
    """``window`` grown to hold ``cell`` (the robot may stand outside the known area, e.g. on an
    all-unknown map, whose window is empty)."""
    (rows, cols), (r, c) = window, (int(cell[0]), int(cell[1]))
    if rows.stop <= rows.start or cols.stop <= cols.start:
        return slice(r, r + 1), slice(c, c + 1)
    return slice(min(rows.start, r), max(rows.stop, r + 1)), slice(min(cols.start, c), max(cols.stop, c + 1))


class Decision:
    """Frontiers, geodesic field and paths for one observation, for one robot.

    The traversable mask keeps ``robot.radius_m`` of clearance from occupied cells (SPEC §2): the
    robot model is the caller's (the scene's, or the waypoint module's config), never a default.
    """

    def __init__(
        self,
        obs: Observation,
        robot: RobotModel,
        blacklist: ArrayLike = (),
        min_frontier_size_m: float = MIN_FRONTIER_SIZE_M,
    ):
        self.obs = obs
        self.robot = robot
        rows, cols = _window_with(obs.window, obs.cell)
        self.offset = np.array([rows.start, cols.start], dtype=np.int64)
        self.cells = obs.internal.cells[rows, cols]
        self.resolution_m = obs.internal.resolution_m
        local = Grid(self.cells, obs.internal.frame)
        self.traversable = traversable_mask(local, robot.radius_m, unknown_blocks=False)
        here = self.to_local(obs.cell)
        self.traversable[here[0], here[1]] = True  # the robot stands where it stands
        self.graph = GridGraph.build(self.traversable, self.resolution_m)
        self.field: GeodesicField = self.graph.field(here[None, :])
        self._blacklist = np.asarray(blacklist, dtype=np.int64).reshape(-1, 2)
        self._min_frontier_size_m = min_frontier_size_m

    def to_local(self, cell: ArrayLike) -> NDArray[np.int64]:
        return np.asarray(cell, dtype=np.int64) - self.offset

    def to_global(self, cell: ArrayLike) -> NDArray[np.int64]:
        return np.asarray(cell, dtype=np.int64) + self.offset

    @cached_property
    def frontiers(self) -> list[FrontierCluster]:
        """Reachable frontier clusters away from earlier subgoals, in full-grid cells.

        [ours] When no cluster reaches the minimum size, smaller ones are kept rather than ending
        the search: a narrow gap between furniture may be the only way on.
        """
        out = self._frontiers(self._min_frontier_size_m)
        return out if out else self._frontiers(0.0)

    def _frontiers(self, min_size_m: float) -> list[FrontierCluster]:
        found = find_frontiers(self.cells, self.traversable, self.field.distance_m, self.resolution_m, min_size_m)
        out = []
        for f in found:
            cells = f.cells + self.offset
            if len(self._blacklist):
                d2 = ((cells[:, None, :] - self._blacklist[None, :, :]) ** 2).sum(-1)
                if (d2 <= BLACKLIST_RADIUS_CELLS**2).any():
                    continue
            out.append(FrontierCluster(cells, f.centroid + self.offset, f.size_m, f.goal + self.offset, f.distance_m))
        return out

    def distance_m(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Geodesic distance from the robot to full-grid ``cells`` (inf when unreachable or outside)."""
        return self.field.at(self.to_local(cells))

    def path_to(self, cell: ArrayLike) -> NDArray[np.int64]:
        """Shortest path (full-grid cells) from the robot to ``cell``; empty if unreachable."""
        local = self.to_local(cell)
        if not (0 <= local[0] < self.cells.shape[0] and 0 <= local[1] < self.cells.shape[1]):
            return np.zeros((0, 2), np.int64)
        return self.to_global(self.field.path_from_source(local))

    def reachable_cells(self) -> NDArray[np.int64]:
        """All full-grid cells reachable from the robot."""
        return self.to_global(np.argwhere(np.isfinite(self.field.distance_m)))

    def nearest_reachable(self, world_xy: ArrayLike) -> NDArray[np.int64] | None:
        """The reachable cell nearest (Euclidean) to a world point."""
        reach = np.argwhere(np.isfinite(self.field.distance_m))
        if len(reach) == 0:
            return None
        target = self.to_local(self.obs.internal.world_to_cell(np.asarray(world_xy)))
        k = int(np.argmin(((reach - target) ** 2).sum(axis=1)))
        return self.to_global(reach[k])

    def unknown_side_yaw(self, cell: ArrayLike, radius_m: float = 2.0) -> float | None:
        """Heading from ``cell`` toward the mean of nearby unknown cells (None if none)."""
        local = self.to_local(cell)
        reach = int(radius_m / self.resolution_m)
        r0, c0 = max(0, local[0] - reach), max(0, local[1] - reach)
        patch = self.cells[r0 : local[0] + reach + 1, c0 : local[1] + reach + 1] == UNKNOWN
        if not patch.any():
            return None
        mean = np.argwhere(patch).mean(axis=0) + (r0, c0) - local
        if not mean.any():
            return None
        return math.atan2(mean[0], mean[1])
