"""The one planner interface (SPEC §7) and behaviour shared by every planner.

A planner is reset once per episode and then asked for a subgoal at each decision. It reads only
the :class:`~alcon.sim.observation.Observation` inside the :class:`Decision`; ``truth`` is given
at reset for the oracle alone.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import numpy as np

from alcon.planning.decision import Decision, Subgoal
from alcon.sim.detection import Detection
from alcon.sim.episodes import EpisodeSpec
from alcon.sim.observation import Observation

APPROACH_RADIUS_M: float = 1.2
"""Approach a detected target-label object to within this distance (inside the 1.6 m success radius)."""


class Planner(abc.ABC):
    """Base class: given the observation, return a subgoal cell."""

    name: ClassVar[str]
    goes_to_detected_targets: ClassVar[bool] = True
    """Whether a detected instance of the target label is approached directly (all but ``rf``)."""

    def reset(self, obs: Observation, rng: np.random.Generator, truth: EpisodeSpec | None = None) -> None:
        """Start an episode. ``rng`` is the planner's own stream; ``truth`` is for the oracle only."""
        self.rng = rng
        self._approached: set[tuple[str, int]] = set()

    def plan(self, decision: Decision) -> Subgoal | None:
        """The next subgoal, or None when there is nothing left to explore."""
        if self.goes_to_detected_targets:
            goal = self.approach_detected_target(decision)
            if goal is not None:
                return goal
        return self.choose(decision)

    @abc.abstractmethod
    def choose(self, decision: Decision) -> Subgoal | None:
        """The planner's own rule."""

    def approach_detected_target(self, decision: Decision) -> Subgoal | None:
        """Go to the nearest detected, not yet inspected object whose label is a target label.

        Other instances of the label are strong cues but not success (SPEC §3), so each one is
        inspected once and then left alone.
        """
        obs = decision.obs
        best: tuple[float, Subgoal, tuple[str, int]] | None = None
        for det in obs.detections:
            key = (det.kind, det.source_id)
            if det.kind != "object" or det.label not in obs.target_labels or key in self._approached:
                continue
            goal = approach_cell(decision, det)
            if goal is None:
                continue
            d = float(decision.distance_m(goal.cell))
            if d <= 0.15:  # already here and looking: it was not the target
                self._approached.add(key)
                continue
            if best is None or d < best[0]:
                best = (d, goal, key)
        return None if best is None else best[1]


def approach_cell(decision: Decision, det: Detection, radius_m: float = APPROACH_RADIUS_M) -> Subgoal | None:
    """The reachable cell nearest the robot within ``radius_m`` of a detected box, facing it."""
    frame = decision.obs.internal.frame
    cx, cy = det.center_xy
    hx, hy = det.size_xy[0] / 2, det.size_xy[1] / 2
    (r0, c0), (r1, c1) = frame.world_to_cell([[cx - hx - radius_m, cy - hy - radius_m], [cx + hx + radius_m, cy + hy + radius_m]])
    rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
    cells = np.stack([rr.ravel(), cc.ravel()], axis=-1)
    dist = decision.distance_m(cells)
    xy = frame.cell_to_world(cells)
    dx = np.maximum(np.abs(xy[:, 0] - cx) - hx, 0.0)
    dy = np.maximum(np.abs(xy[:, 1] - cy) - hy, 0.0)
    ok = np.isfinite(dist) & (np.hypot(dx, dy) <= radius_m)
    if not ok.any():
        return None
    k = int(np.argmin(np.where(ok, dist, np.inf)))
    look = (float(np.clip(xy[k, 0], cx - hx, cx + hx)), float(np.clip(xy[k, 1], cy - hy, cy + hy)))
    return Subgoal((int(cells[k, 0]), int(cells[k, 1])), look)
