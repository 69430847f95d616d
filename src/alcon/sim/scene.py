"""Per-workspace geometry, computed once and shared by every episode on it (SPEC §2, §5, §14).

A scene has two grids. The robot lives on the *planning grid*: the workspace resampled to
``planning_resolution_m`` (0.1 m, the paper's cells; :mod:`alcon.world.resample`), where the
simulator senses, maps, detects and drives, exactly as a robot stack would hand its map to the
planner. Ground truth lives on the *true map* at its own resolution (:class:`GroundTruth`): the
success regions, the geodesic distance to them (l and the distance to goal) and recognition of
the target. For a map already at the planning resolution the two are one and the same objects.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from alcon.sim.robot import RobotModel
from alcon.sim.sensor import FovSensor
from alcon.world.geodesic import GeodesicField, GridGraph
from alcon.world.grid import FREE, Grid
from alcon.world.resample import PLANNING_RESOLUTION_M, resample_grid, sample_nearest, source_ranges
from alcon.world.traversability import main_component, traversable_mask
from alcon.world.workspace import Workspace

GOAL_FIELD_CACHE: int = 16
"""Goal fields kept per scene (each is one float per cell)."""

GOAL_FIELD_LIMIT_M: float = 250.0
"""Geodesic search radius around goals: max start distance plus the path budget, with margin."""


class GroundTruth:
    """A workspace at its own resolution: traversable area, sensor, success regions and goal fields."""

    def __init__(self, workspace: Workspace, robot: RobotModel = RobotModel()):
        self.workspace = workspace
        self.grid = workspace.grid
        self.robot = robot
        self.traversable: NDArray[np.bool_] = main_component(traversable_mask(workspace.grid, robot.radius_m))
        """Robot-centre cells of the main 8-connected component (SPEC §2)."""
        self.opaque: NDArray[np.bool_] = workspace.grid.cells != FREE
        self.sensor = FovSensor(self.opaque, workspace.grid.resolution_m, robot.fov)
        self.object_id: NDArray[np.int32] = workspace.object_id_map()
        self._regions: dict[int, NDArray[np.int64]] = {}
        self._goal_fields: dict[tuple[int, ...], GeodesicField] = {}
        self._object_cells: dict[int, NDArray[np.int64]] = {}

    @cached_property
    def graph(self) -> GridGraph:
        return GridGraph.build(self.traversable, self.grid.resolution_m)

    def object_cells(self, object_id: int) -> NDArray[np.int64]:
        """``(n, 2)`` cells the object owns in :attr:`object_id` (cached)."""
        if object_id not in self._object_cells:
            self._object_cells[object_id] = np.argwhere(self.object_id == object_id)
        return self._object_cells[object_id]

    def success_region(self, object_id: int) -> NDArray[np.int64]:
        """``(n, 2)`` traversable cells within the recognition radius of the object box that see one of its cells.

        Line of sight uses the sensor's own rays, so a robot standing in the region and facing
        the object recognises it (SPEC §5). Only the object's rim cells, those with a free
        4-neighbour, need testing: a ray enters a cell from a 4-neighbour or slips in between two,
        so it reaches no other cell (inner cells, and faces against a wall or another object).
        Each candidate is tried against its nearest rim cell first, and only the few that do not
        see it against the others.
        """
        if object_id in self._regions:
            return self._regions[object_id]
        obj = self.workspace.objects[object_id]
        radius_m = self.robot.recognition_radius_m
        frame = self.grid.frame
        rows, cols = self.grid.shape
        x0, y0, x1, y1 = obj.bounds_xy
        (r0, c0), (r1, c1) = frame.world_to_cell([[x0 - radius_m, y0 - radius_m], [x1 + radius_m, y1 + radius_m]])
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, rows - 1), min(c1, cols - 1)
        rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
        cand = np.stack([rr.ravel(), cc.ravel()], axis=-1)
        cand = cand[self.traversable[cand[:, 0], cand[:, 1]]]
        cand = cand[obj.distance_m(frame.cell_to_world(cand)) <= radius_m]
        own = self.object_id == object_id
        cells = np.argwhere(own[max(r0 - 1, 0) : r1 + 2, max(c0 - 1, 0) : c1 + 2]) + (max(r0 - 1, 0), max(c0 - 1, 0))
        padded = np.pad(self.opaque, 1, constant_values=True)
        enclosed = (
            padded[cells[:, 0], cells[:, 1] + 1] & padded[cells[:, 0] + 2, cells[:, 1] + 1]
            & padded[cells[:, 0] + 1, cells[:, 1]] & padded[cells[:, 0] + 1, cells[:, 1] + 2]
        )
        rim = cells[~enclosed]
        if len(cand) and len(rim):
            seen = self._sees_rim(cand, rim)
            cand = cand[seen]
        else:
            cand = cand[:0]
        region: NDArray[np.int64] = cand
        self._regions[object_id] = region
        return region

    def _sees_rim(self, cand: NDArray[np.int64], rim: NDArray[np.int64], chunk: int = 1 << 18) -> NDArray[np.bool_]:
        """Whether each candidate cell has line of sight to any rim cell."""
        _, nearest = cKDTree(rim).query(cand)
        seen = self.sensor.line_of_sight(cand, rim[np.asarray(nearest, dtype=np.int64)])
        todo = np.flatnonzero(~seen)
        per = max(1, chunk // max(len(rim), 1))
        for i in range(0, len(todo), per):
            part = todo[i : i + per]
            pairs = self.sensor.line_of_sight(np.repeat(cand[part], len(rim), axis=0), np.tile(rim, (len(part), 1)))
            seen[part] = pairs.reshape(len(part), len(rim)).any(axis=1)
        return seen

    def goal_field(self, object_ids: list[int]) -> GeodesicField:
        """Geodesic distance to the nearest success region of any of ``object_ids`` (cached).

        The same field gives the start's l when an episode is sampled and every planner's final
        distance to goal; on a building floor it is the costliest single computation.
        """
        key = tuple(sorted(object_ids))
        if key not in self._goal_fields:
            regions = [self.success_region(i) for i in key]
            sources = np.concatenate(regions) if regions else np.zeros((0, 2), np.int64)
            if len(self._goal_fields) >= GOAL_FIELD_CACHE:
                self._goal_fields.pop(next(iter(self._goal_fields)))
            self._goal_fields[key] = self.graph.field(sources, limit_m=GOAL_FIELD_LIMIT_M)
        return self._goal_fields[key]

    def recognises(self, world_xy: ArrayLike, yaw_rad: float, object_ids: NDArray[np.int64]) -> bool:
        """Whether a robot at ``world_xy`` facing ``yaw_rad`` sees a cell of any of ``object_ids``
        within the recognition radius of its box (SPEC §3), on this map."""
        xy = np.asarray(world_xy, dtype=np.float64)
        near = [int(i) for i in object_ids if self.workspace.objects[int(i)].distance_m(xy) <= self.robot.recognition_radius_m]
        if not near:
            return False
        cell = self.grid.world_to_cell(xy)
        cells = np.concatenate([self.object_cells(i) for i in near])
        return self.sensor.sees_any((int(cell[0]), int(cell[1])), yaw_rad, cells)


def planning_workspace(workspace: Workspace, resolution_m: float = PLANNING_RESOLUTION_M) -> Workspace:
    """``workspace`` on its planning grid: the conservatively resampled grid, room ids by nearest
    cell, the same objects and rooms (world boxes). The workspace itself when nothing changes."""
    grid = resample_grid(workspace.grid, resolution_m)
    if grid is workspace.grid:
        return workspace
    rooms = None if workspace.room_ids is None else sample_nearest(workspace.room_ids, workspace.grid.frame, grid.frame)
    return replace(workspace, grid=grid, room_ids=rooms)


class Scene:
    """A workspace on the planning grid plus its traversable area, graph and sensor, and its ground
    truth (:class:`GroundTruth`), all for one robot."""

    def __init__(self, workspace: Workspace, robot: RobotModel = RobotModel(), planning_resolution_m: float = PLANNING_RESOLUTION_M):
        self.truth = GroundTruth(workspace, robot)
        """The true map at its own resolution: success, l and the distance to goal are judged here."""
        self.workspace = planning_workspace(workspace, planning_resolution_m)
        """The workspace on the planning grid, where the robot senses and moves."""
        self.grid: Grid = self.workspace.grid
        self.robot = robot
        """The robot every episode on this scene runs (its simulation detects and recognises with it)."""
        self.same_grid = self.workspace is workspace
        """Whether the planning grid is the true map itself (then every array below is the truth's)."""
        if self.same_grid:
            self.traversable: NDArray[np.bool_] = self.truth.traversable
            self.opaque: NDArray[np.bool_] = self.truth.opaque
            self.sensor = self.truth.sensor
            self.object_id: NDArray[np.int32] = self.truth.object_id
        else:
            self.traversable = main_component(traversable_mask(self.grid, robot.radius_m))
            self.opaque = self.grid.cells != FREE
            self.sensor = FovSensor(self.opaque, self.grid.resolution_m, robot.fov)
            self.object_id = self.workspace.object_id_map()
        """Robot-centre cells of the main 8-connected component of the planning grid (SPEC §2), its
        opacity, the sensor on it and the per-cell object id."""

    @cached_property
    def graph(self) -> GridGraph:
        return self.truth.graph if self.same_grid else GridGraph.build(self.traversable, self.grid.resolution_m)

    def success_region(self, object_id: int) -> NDArray[np.int64]:
        """The object's success region, in cells of the true map (:meth:`GroundTruth.success_region`)."""
        return self.truth.success_region(object_id)

    def goal_field(self, object_ids: list[int]) -> GeodesicField:
        """The ground-truth goal field, on the true map (:meth:`GroundTruth.goal_field`)."""
        return self.truth.goal_field(object_ids)

    def truth_cell(self, cells: ArrayLike) -> NDArray[np.int64]:
        """The true map's cell holding the centre of each planning cell (``(..., 2)``)."""
        rc = np.asarray(cells, dtype=np.int64)
        if self.same_grid:
            return rc
        return self.truth.grid.world_to_cell(self.grid.cell_to_world(rc))

    def goal_distance_m(self, object_ids: list[int]) -> NDArray[np.float64]:
        """Per planning cell, the least ground-truth distance to goal over the true cells it overlaps
        (at the same resolution, the goal field itself)."""
        field = self.goal_field(object_ids).distance_m
        if self.same_grid:
            return field
        truth = self.truth.grid.frame
        (r_lo, r_hi), (c_lo, c_hi) = source_ranges(self.grid.frame, truth, 0), source_ranges(self.grid.frame, truth, 1)
        out = np.full(self.grid.shape, np.inf)
        span_r, span_c = int((r_hi - r_lo).max(initial=0)), int((c_hi - c_lo).max(initial=0))
        ok_r, ok_c = r_hi > r_lo, c_hi > c_lo
        for a in range(span_r):
            rows = np.minimum(r_lo + a, r_hi - 1)[ok_r]
            for b in range(span_c):
                cols = np.minimum(c_lo + b, c_hi - 1)[ok_c]
                block = out[np.ix_(ok_r, ok_c)]
                out[np.ix_(ok_r, ok_c)] = np.minimum(block, field[np.ix_(rows, cols)])
        return out
