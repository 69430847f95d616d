"""The robot in the world: motion along paths, observation and success (SPEC §3, §4).

The robot follows its path cell by cell and observes every 0.25 m, heading along the direction
of motion. It starts with a 360 degree scan. Success is recognising a target instance: one of its
cells is visible, within the recognition radius (1.6 m) of the robot. The episode then stops at
once. The robot is the scene's :class:`~alcon.sim.robot.RobotModel`: one model for the sensor,
the success regions, detection and recognition.

The robot senses, maps and drives on the scene's planning grid; recognition is judged on the true
map (:class:`~alcon.sim.scene.GroundTruth`), from the robot's position and heading. What a planner
is told of the robot's own views (visited cells, view distances) is derived from the view poses
and the internal map alone (:mod:`alcon.sim.views`), as a robot stack derives it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from alcon.sim.detection import Detector
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec
from alcon.sim.mapping import InternalMap
from alcon.sim.observation import Observation
from alcon.sim.scene import Scene
from alcon.sim.views import PendingViews, ViewRecord

_HEADING_CELLS = 3  # heading is the direction over the last few cells, not the last 45-degree step


class Simulation:
    """State of one episode run."""

    def __init__(
        self,
        scene: Scene,
        spec: EpisodeSpec,
        config: EpisodeConfig,
        rng: np.random.Generator,
        prior_scene: Scene | None = None,
    ):
        """``scene`` is the world the robot runs in; ``prior_scene`` the one the spec was sampled on,
        which the prior shows, when the world changed since (SPEC §4.2; default ``scene``)."""
        self.scene, self.spec, self.config, self.rng = scene, spec, config, rng
        self.internal = InternalMap(scene.grid)
        self.detector = Detector(scene.workspace, scene.robot)
        self.prior = spec.prior(scene if prior_scene is None else prior_scene)
        self.cell: tuple[int, int] = spec.start_cell
        self.yaw_rad = spec.start_yaw
        self.path_m = 0.0
        self.decisions = 0
        self.success = False
        self.trajectory: list[tuple[int, int]] = [spec.start_cell]
        """Every cell the robot has stood on, in order."""
        self.views = ViewRecord(scene.grid.shape, scene.grid.resolution_m, scene.robot)
        """The robot's record of its view poses, derived when a planner reads it (:mod:`alcon.sim.views`)."""
        self.view_poses: list[tuple[float, float, float]] = []
        """The pose (x m, y m, yaw rad) of every view taken: the pose stream a robot stack has."""
        self._targets = {t.object_id: scene.workspace.objects[t.object_id] for t in spec.targets}
        self._target_ids = np.array(sorted(self._targets), dtype=np.int64)

    @property
    def world_xy(self) -> NDArray[np.float64]:
        return self.scene.grid.cell_to_world(self.cell)

    @property
    def out_of_budget(self) -> bool:
        c = self.config
        return self.decisions >= c.max_decisions or self.path_m >= c.max_path_m - 1e-9

    @property
    def done(self) -> bool:
        return self.success or self.out_of_budget

    def observe(self) -> NDArray[np.int64]:
        """Take one view; map it, detect, and check recognition. Returns the visible cells."""
        visible = self.scene.sensor.visible_cells(self.cell, self.yaw_rad)
        self.internal.integrate(visible)
        self.views.add(self.cell, self.yaw_rad)
        xy = self.world_xy
        self.view_poses.append((float(xy[0]), float(xy[1]), float(self.yaw_rad)))
        self.detector.update(visible, xy, self.decisions, self.rng)
        if self.scene.same_grid:
            ids = self.scene.object_id[visible[:, 0], visible[:, 1]]
            for oid in np.intersect1d(ids, self._target_ids):
                if self._targets[int(oid)].distance_m(xy) <= self.scene.robot.recognition_radius_m:
                    self.success = True
        elif self.scene.truth.recognises(xy, self.yaw_rad, self._target_ids):
            self.success = True
        return visible

    def distance_to_goal_m(self) -> float:
        """Ground-truth geodesic distance to the nearest success region (0 after success)."""
        if self.success:
            return 0.0
        return float(self.scene.goal_distance_m(self.spec.object_ids, self.config.goal_reach_m)[self.cell])

    def scan(self) -> None:
        """The 360 degree scan: ``scan_views`` evenly spaced views from the current heading."""
        base = self.yaw_rad
        for k in range(self.config.scan_views):
            self.yaw_rad = base + 2 * math.pi * k / self.config.scan_views
            self.observe()
            if self.success:
                return

    def turn_to(self, yaw_rad: float) -> None:
        self.yaw_rad = float(yaw_rad)
        self.observe()

    def follow(self, path: NDArray[np.int64]) -> int:
        """Drive along ``path`` (cells, starting at the robot), observing every 0.25 m.

        Stops early on success, when the path budget runs out, or before a cell the robot
        cannot truly occupy (a bump: the internal map said free, the world disagrees).
        Returns the number of cells advanced.
        """
        res = self.scene.grid.resolution_m
        since_view = 0.0
        moved = 0
        for r, c in path[1:] if len(path) and tuple(path[0]) == self.cell else path:
            r, c = int(r), int(c)
            if not self.scene.traversable[r, c]:
                # A bump: look at what stopped us, so the internal map learns it.
                self.yaw_rad = math.atan2(r - self.cell[0], c - self.cell[1])
                before = int(self.internal.known.sum())
                self.observe()
                if int(self.internal.known.sum()) == before:
                    self.scan()
                return moved
            step = math.hypot(r - self.cell[0], c - self.cell[1]) * res
            self.path_m += step
            since_view += step
            self.cell = (r, c)
            self.trajectory.append(self.cell)
            moved += 1
            back = self.trajectory[max(0, len(self.trajectory) - 1 - _HEADING_CELLS)]
            if back != self.cell:
                self.yaw_rad = math.atan2(r - back[0], c - back[1])
            if since_view >= self.config.observe_every_m - 1e-9:
                since_view -= self.config.observe_every_m  # carry the remainder: a view every 0.25 m
                self.observe()
                if self.success or self.path_m >= self.config.max_path_m - 1e-9:
                    return moved
        if since_view > 1e-9:
            self.observe()
        return moved

    def observation(self) -> Observation:
        """What the planner is told now; the views since the last one are derived if it reads them."""
        return Observation(
            internal=self.internal.grid,
            window=self.internal.known_window(),
            cell=self.cell,
            world_xy=tuple(float(v) for v in self.world_xy),  # type: ignore[arg-type]
            yaw_rad=self.yaw_rad,
            detections=tuple(self.detector.all),
            target_labels=tuple(t.label for t in self.spec.targets),
            prior=self.prior,
            decision=self.decisions,
            visited_cells=self.views.visited_cells,
            view_distance_m=PendingViews(self.views, self.internal.grid.cells),
        )
