"""Per-workspace ground-truth geometry, computed once and shared by every episode on it."""

from __future__ import annotations

from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from alcon.sim.robot import RobotModel
from alcon.sim.sensor import FovSensor
from alcon.world.geodesic import GeodesicField, GridGraph
from alcon.world.grid import FREE
from alcon.world.traversability import main_component, traversable_mask
from alcon.world.workspace import Workspace

GOAL_FIELD_CACHE: int = 16
"""Goal fields kept per scene (each is one float per cell)."""

GOAL_FIELD_LIMIT_M: float = 250.0
"""Geodesic search radius around goals: max start distance plus the path budget, with margin."""


class Scene:
    """A workspace plus its true traversable area, graph, sensor and success regions, all for one robot."""

    def __init__(self, workspace: Workspace, robot: RobotModel = RobotModel()):
        self.workspace = workspace
        self.grid = workspace.grid
        self.robot = robot
        """The robot every episode on this scene runs (its simulation detects and recognises with it)."""
        self.traversable: NDArray[np.bool_] = main_component(traversable_mask(workspace.grid, robot.radius_m))
        """Robot-centre cells of the main 8-connected component (SPEC §2)."""
        self.opaque: NDArray[np.bool_] = workspace.grid.cells != FREE
        self.sensor = FovSensor(self.opaque, workspace.grid.resolution_m, robot.fov)
        self.object_id: NDArray[np.int32] = workspace.object_id_map()
        self._regions: dict[int, NDArray[np.int64]] = {}
        self._goal_fields: dict[tuple[int, ...], GeodesicField] = {}

    @cached_property
    def graph(self) -> GridGraph:
        return GridGraph.build(self.traversable, self.grid.resolution_m)

    def success_region(self, object_id: int) -> NDArray[np.int64]:
        """``(n, 2)`` traversable cells within the recognition radius of the object box that see one of its cells.

        Line of sight uses the sensor's own rays, so a robot standing in the region and facing
        the object recognises it (SPEC §5). Only the object's rim cells need testing: a ray to an
        inner cell crosses the rim first.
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
        padded = np.pad(own, 1)
        inner = (
            padded[cells[:, 0], cells[:, 1] + 1] & padded[cells[:, 0] + 2, cells[:, 1] + 1]
            & padded[cells[:, 0] + 1, cells[:, 1]] & padded[cells[:, 0] + 1, cells[:, 1] + 2]
        )
        rim = cells[~inner]
        if len(cand) and len(rim):
            pairs_from = np.repeat(cand, len(rim), axis=0)
            pairs_to = np.tile(rim, (len(cand), 1))
            seen = self.sensor.line_of_sight(pairs_from, pairs_to).reshape(len(cand), len(rim)).any(axis=1)
            cand = cand[seen]
        else:
            cand = cand[:0]
        region: NDArray[np.int64] = cand
        self._regions[object_id] = region
        return region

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
