"""``alcon+``: belief-aware ALCON (SPEC §12) [beyond].

A belief over the PVP's true position, in the internal map's frame:

* **prior**: for each candidate, a disk of radius K around its predicted PVP. Cells the prior map
  calls free, or the internal map knows to be free, weigh 1; other unknown cells weigh
  ``unknown_weight``; cells known to be blocked weigh 0;
* **negative information**: the PVP sees its landmark from within 1.6 m, so a cell whose 1.6 m
  neighbourhood has been *inspected* without a target-label detection is unlikely. Its weight is
  multiplied by ``1 − seen_discount · (inspected share of that neighbourhood)``. A cell counts as
  inspected when it is known and the robot has stood within ``inspect_radius_m`` of it: small
  landmarks are detected only from close by, so space merely seen from afar proves little;
* **semantic likelihood**: the TFP score map, blurred over 2 m, multiplies the weight by
  ``1 + semantic_gain · score/255``.

The subgoal is the frontier with the most belief mass within sensor range, per metre of
geodesic cost, plus a small pull toward the belief's mean so that distant disks still attract.
Hysteresis keeps the current goal unless another is better by more than 10%. A
prior-consistency monitor declares the prior failed when the disk keeps less than 5% of its
initial mass while no target is seen, and hands over to the ON planner (recovery, SPEC §4.7).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, signal

from alcon.planning.base import Planner
from alcon.planning.decision import Decision, Subgoal
from alcon.semantics.score_map import draw_disk
from alcon.sim.episodes import EpisodeSpec
from alcon.sim.observation import Observation
from alcon.world.grid import FREE, UNKNOWN

ScoreFn = Callable[[Decision], NDArray[np.uint8]]
"""Returns the TFP score map over the whole internal grid."""


@dataclass(frozen=True)
class BeliefConfig:
    """Parameters of ``alcon+`` [beyond]."""

    unknown_weight: float = 0.3
    """Prior weight of a disk cell that neither map calls free."""
    viewpoint_radius_m: float = 1.6
    """A PVP sees its landmark from within this distance (the success radius)."""
    seen_discount: float = 0.99
    """How much a fully inspected, landmark-free neighbourhood lowers a cell's weight."""
    inspect_radius_m: float = 2.0
    """Known cells within this distance of where the robot has stood count as inspected."""
    semantic_gain: float = 2.0
    """Weight multiplier per unit of blurred TFP score."""
    semantic_blur_m: float = 2.0
    """Radius over which a semantic score supports nearby cells."""
    sensor_range_m: float = 3.2
    """A frontier's view reaches this far."""
    pull: float = 0.2
    """Weight of the pull toward the belief mean, relative to the mass seen."""
    hysteresis: float = 0.1
    """Keep the current goal unless its value falls more than this fraction below the best."""
    failure_mass: float = 0.05
    """The prior fails when its mass falls below this share of the initial mass."""


def _disk(radius_cells: float) -> NDArray[np.float64]:
    r = int(math.ceil(radius_cells))
    dr, dc = np.mgrid[-r : r + 1, -r : r + 1]
    return (np.hypot(dr, dc) <= radius_cells).astype(float)


class BeliefPlanner(Planner):
    """``alcon+``: frontier choice by reachable belief mass per metre, with prior-failure recovery."""

    name = "alcon+"

    def __init__(self, fallback: Planner, score_fn: ScoreFn | None = None, config: BeliefConfig = BeliefConfig()):
        self.fallback = fallback
        self.score_fn = score_fn
        self.config = config

    def reset(self, obs: Observation, rng: np.random.Generator, truth: EpisodeSpec | None = None) -> None:
        super().reset(obs, rng, None)
        self.fallback.reset(obs, rng, None)
        self.prior_failed = False
        self._initial_mass: float | None = None
        self._goal: tuple[int, int] | None = None
        self.belief: NDArray[np.float64] | None = None
        self.belief_offset = np.zeros(2, dtype=np.int64)

    # The belief lives on a window covering the known area and every prior disk.
    def _window(self, decision: Decision) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        obs = decision.obs
        lo = decision.offset.copy()
        hi = decision.offset + decision.cells.shape
        res = decision.resolution_m
        for (x, y), k in zip(obs.prior.predictions_xy, obs.prior.k_m):
            c = obs.internal.world_to_cell((x, y))
            r = int(math.ceil(k / res)) + 1
            lo = np.minimum(lo, c - r)
            hi = np.maximum(hi, c + r + 1)
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, obs.internal.shape)
        return lo, hi

    def update_belief(self, decision: Decision) -> NDArray[np.float64]:
        """Recompute the belief over its window; returns it (also kept as ``self.belief``)."""
        c = self.config
        obs = decision.obs
        res = decision.resolution_m
        lo, hi = self._window(decision)
        cells = obs.internal.cells[lo[0] : hi[0], lo[1] : hi[1]]
        prior_free = obs.prior.grid.cells[lo[0] : hi[0], lo[1] : hi[1]] == FREE
        rr, cc = np.mgrid[lo[0] : hi[0], lo[1] : hi[1]]
        xy = obs.internal.cell_to_world(np.stack([rr, cc], axis=-1))
        disk = np.zeros(cells.shape, dtype=bool)
        for (px, py), k in zip(obs.prior.predictions_xy, obs.prior.k_m):
            disk |= np.hypot(xy[..., 0] - px, xy[..., 1] - py) <= max(k, res)
        known_free = cells == FREE
        unknown = cells == UNKNOWN
        weight = np.where(prior_free | known_free, 1.0, np.where(unknown, c.unknown_weight, 0.0)) * disk
        if self._initial_mass is None:
            self._initial_mass = float(weight.sum())
        # Negative information: inspected share of each cell's viewpoint neighbourhood.
        stood = np.zeros(cells.shape, dtype=bool)
        visited = obs.visited_cells - lo
        visited = visited[((visited >= 0) & (visited < cells.shape)).all(axis=1)]
        stood[visited[:, 0], visited[:, 1]] = True
        near = ndimage.distance_transform_edt(~stood) * res <= c.inspect_radius_m if stood.any() else stood
        kernel = _disk(c.viewpoint_radius_m / res)
        seen_share = signal.fftconvolve((near & ~unknown).astype(float), kernel, mode="same") / kernel.sum()
        weight *= 1.0 - c.seen_discount * np.clip(seen_share, 0.0, 1.0)
        if self.score_fn is not None:
            scores = self._scores_on(decision, lo, hi)
            if scores.any():
                # Scores are a few points: max-composite one disk per point instead of a
                # full-window maximum filter.
                blurred = np.zeros(scores.shape, dtype=np.uint8)
                for rc in np.argwhere(scores > 0):
                    draw_disk(blurred, rc, c.semantic_blur_m / res, int(scores[rc[0], rc[1]]))
                weight *= 1.0 + c.semantic_gain * blurred / 255.0
        self.belief, self.belief_offset = weight, lo
        return weight

    def _scores_on(self, decision: Decision, lo: NDArray[np.int64], hi: NDArray[np.int64]) -> NDArray[np.float64]:
        assert self.score_fn is not None
        return self.score_fn(decision)[lo[0] : hi[0], lo[1] : hi[1]].astype(float)

    def choose(self, decision: Decision) -> Subgoal | None:
        if self.prior_failed:
            return self.fallback.choose(decision)
        c = self.config
        belief = self.update_belief(decision)
        mass = float(belief.sum())
        if self._initial_mass and mass < c.failure_mass * self._initial_mass:
            self.prior_failed = True
            return self.fallback.choose(decision)
        frontiers = decision.frontiers
        if not frontiers:
            return None
        res = decision.resolution_m
        seen = signal.fftconvolve(belief, _disk(c.sensor_range_m / res), mode="same")
        goals = np.array([f.goal for f in frontiers]) - self.belief_offset
        inside = (goals >= 0).all(axis=1) & (goals < belief.shape).all(axis=1)
        mass_seen = np.zeros(len(frontiers))
        mass_seen[inside] = seen[goals[inside, 0], goals[inside, 1]]
        rows, cols = np.nonzero(belief)
        if len(rows):
            w = belief[rows, cols]
            mean = np.array([np.average(rows, weights=w), np.average(cols, weights=w)])
            straight_m = np.hypot(*(goals - mean).T) * res
            pull = c.pull * mass / (1.0 + straight_m)
        else:
            pull = np.zeros(len(frontiers))
        cost_m = np.array([f.distance_m for f in frontiers]) + 1.0
        value = (mass_seen + pull) / cost_m
        best = int(np.argmax(value))
        if self._goal is not None:
            keep = [i for i, f in enumerate(frontiers) if tuple(f.goal) == self._goal]
            if keep and value[keep[0]] >= (1.0 - c.hysteresis) * value[best]:
                best = keep[0]
        goal = frontiers[best].goal
        self._goal = (int(goal[0]), int(goal[1]))
        return Subgoal(self._goal)
