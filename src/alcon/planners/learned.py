"""The learned planners ``on``, ``alc`` and ``alcon`` (SPEC §9–§11, paper §RLP, §Integrating).

All three build a score map on a *canvas*: the known window of the internal map, grown to hold
every prior disk, so that the crop of SPEC §9 sees both the mapped region and the scores.

* ``on``: f_ON on the ON score map (the TFP score map's top-3 disks), monitored by TFP: if the
  TFP subgoal p_M and the network's p_I are more than G = 5 m apart, p = 0.7·p_M + 0.3·p_I,
  else p = p_M.
* ``alc``: f_ALC on one 255 disk of radius 2 m per predicted PVP.
* ``alcon``: p = w_ALC(K)·p_ALC + (1 − w_ALC)·p_ON; an output outside the map is invalid and the
  other is used. w_ALC(K) is the calibrated inverse-variance rule by default (SPEC §11).

The chosen point snaps to the nearest reachable frontier cell (Euclidean), as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alcon.learning.fusion import FusionConfig, fuse, resolve_fusion
from alcon.learning.weights import SubgoalRegressor
from alcon.planners.base import NOTHING, Choice, Planner
from alcon.planners.tfp import TrainingFreePlanner
from alcon.planning.decision import Decision, Subgoal
from alcon.semantics.score_map import DISK_RADIUS_M, draw_disk, on_score_map
from alcon.sim.observation import Observation
from alcon.world.grid import UNKNOWN

Points = dict[str, tuple[float, float]]
"""Named points of a choice, in metres (see :attr:`Choice.points_xy`)."""


@dataclass(frozen=True)
class MonitorConfig:
    """The TFP monitor of the ON model (paper §RLP)."""

    gate_m: float = 5.0
    """G: blend only when p_M and p_I are farther apart than this."""
    tfp_share: float = 0.7
    """Share of p_M in the blend."""


def window_with_disks(
    decision: Decision, radii_m: list[float], known: bool = True
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Full-grid ``(lo, hi)`` cells of the decision's known window (or, with ``known=False``, of
    nothing) grown to hold a disk of each radius around the matching predicted PVP, clipped to
    the grid."""
    obs = decision.obs
    if known:
        lo, hi = decision.offset.copy(), decision.offset + decision.cells.shape
    else:
        lo, hi = np.array(obs.internal.shape, dtype=np.int64), np.zeros(2, dtype=np.int64)
    for xy, radius_m in zip(obs.prior.predictions_xy, radii_m, strict=True):
        c = obs.internal.world_to_cell(xy)
        r = int(math.ceil(radius_m / decision.resolution_m)) + 1
        lo, hi = np.minimum(lo, c - r), np.maximum(hi, c + r + 1)
    return np.maximum(lo, 0), np.minimum(hi, obs.internal.shape)


def alc_disk_map(shape: tuple[int, int], offset: ArrayLike, centres_rc: ArrayLike, resolution_m: float) -> NDArray[np.uint8]:
    """The ALC score map over a window of ``shape`` at full-grid ``offset``: a 255 disk of radius
    2 m at each continuous full-grid cell of ``centres_rc``."""
    out = np.zeros(shape, dtype=np.uint8)
    for centre in np.asarray(centres_rc, dtype=np.float64).reshape(-1, 2):
        draw_disk(out, centre - np.asarray(offset), DISK_RADIUS_M / resolution_m, 255)
    return out


@dataclass
class Canvas:
    """A window of the internal map in which score maps are drawn."""

    offset: NDArray[np.int64]
    """Full-grid cell of the canvas' (0, 0)."""
    mapped: NDArray[np.bool_]
    """Known cells of the internal map inside the canvas."""
    resolution_m: float = field(default=0.1)

    @classmethod
    def for_decision(cls, decision: Decision) -> Canvas:
        obs = decision.obs
        lo, hi = window_with_disks(decision, [DISK_RADIUS_M] * len(obs.prior.predictions_xy))
        mapped = obs.internal.cells[lo[0] : hi[0], lo[1] : hi[1]] != UNKNOWN
        return cls(lo, mapped, decision.resolution_m)

    def crop(self, full_map: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """The canvas' part of a map drawn over the whole internal grid."""
        h, w = self.mapped.shape
        return full_map[self.offset[0] : self.offset[0] + h, self.offset[1] : self.offset[1] + w]


def in_map(decision: Decision, cell_rc: NDArray[np.float64] | None) -> bool:
    if cell_rc is None or not np.all(np.isfinite(cell_rc)):
        return False
    rows, cols = decision.obs.internal.shape
    return bool(0 <= cell_rc[0] < rows and 0 <= cell_rc[1] < cols)


def snap_to_frontier(decision: Decision, cell_rc: NDArray[np.float64]) -> Subgoal | None:
    """The reachable frontier cell nearest (Euclidean) to a point (SPEC §11)."""
    cells = [f.cells[np.isfinite(decision.distance_m(f.cells))] for f in decision.frontiers]
    cells = [c for c in cells if len(c)]
    if not cells:
        return None
    all_cells = np.concatenate(cells)
    k = int(np.argmin(((all_cells - np.asarray(cell_rc)) ** 2).sum(axis=1)))
    return Subgoal.at(all_cells[k])


def _xy(decision: Decision, cell_rc: NDArray[np.float64]) -> tuple[float, float]:
    x, y = decision.obs.internal.cell_to_world(cell_rc)
    return float(x), float(y)


def snapped_choice(decision: Decision, p: NDArray[np.float64] | None, points: Points) -> Choice:
    """The frontier cell nearest ``p`` (full-grid float cell), with the points behind it."""
    goal = None if p is None else snap_to_frontier(decision, p)
    return NOTHING if goal is None else Choice(goal, "frontier", points)


class LearnedOn(Planner):
    """``on``: f_ON on the ON score map, monitored by TFP."""

    name = "on"

    def __init__(self, tfp: TrainingFreePlanner | None = None, model: SubgoalRegressor | None = None,
                 monitor: MonitorConfig = MonitorConfig()):
        self.tfp = tfp if tfp is not None else TrainingFreePlanner()
        self.model = model if model is not None else SubgoalRegressor("on")
        self.monitor = monitor

    def reset(self, obs: Observation, rng: np.random.Generator) -> None:
        super().reset(obs, rng)
        self.tfp.reset(obs, rng)

    def score_map(self, obs: Observation) -> NDArray[np.uint8]:
        return self.tfp.score_map(obs)

    def point(self, decision: Decision) -> tuple[NDArray[np.float64] | None, Points]:
        """p_ON (full-grid float cell) before snapping, or None when TFP has no frontier; with
        the points behind it (``p_M``, ``p_I``, ``p_ON``)."""
        tfp = self.tfp.choose(decision)
        if "p_M" not in tfp.points_xy:
            return None, {}
        pm = decision.obs.internal.world_to_float_cell(tfp.points_xy["p_M"])
        points: Points = {"p_M": tfp.points_xy["p_M"]}
        p = pm
        canvas = Canvas.for_decision(decision)
        tfp_scores = canvas.crop(self.tfp.scores(decision.obs))
        if tfp_scores.any():  # else f_ON would see an empty map
            scores = on_score_map(tfp_scores, decision.resolution_m)
            pi = np.asarray(self.model.predict_cell(scores, canvas.mapped, decision.resolution_m), dtype=np.float64) + canvas.offset
            if in_map(decision, pi):
                points["p_I"] = _xy(decision, pi)
                gap_m = float(np.hypot(*(pm - pi))) * decision.resolution_m
                if gap_m > self.monitor.gate_m:
                    p = self.monitor.tfp_share * pm + (1 - self.monitor.tfp_share) * pi
        points["p_ON"] = _xy(decision, p)
        return p, points

    def choose(self, decision: Decision) -> Choice:
        return snapped_choice(decision, *self.point(decision))


class LearnedAlc(Planner):
    """``alc``: f_ALC on the prior's predicted PVP disk(s)."""

    name = "alc"

    def __init__(self, model: SubgoalRegressor | None = None):
        self.model = model if model is not None else SubgoalRegressor("alc")

    def score_map(self, obs: Observation) -> NDArray[np.uint8]:
        """One 255 disk of radius 2 m per predicted PVP, over the whole internal grid."""
        centres = obs.internal.world_to_float_cell(np.asarray(obs.prior.predictions_xy, dtype=float))
        return alc_disk_map(obs.internal.shape, (0, 0), centres, obs.internal.resolution_m)

    def point(self, decision: Decision) -> tuple[NDArray[np.float64] | None, Points]:
        """f_ALC's point for the nearest candidate PVP, with it as ``p_ALC``.

        [ours] With several candidates, f_ALC runs once per candidate's disk: on one map with
        two equal disks a coordinate regressor answers their midpoint, which is neither.
        """
        canvas = Canvas.for_decision(decision)
        robot = np.asarray(decision.obs.cell, dtype=float)
        best: NDArray[np.float64] | None = None
        for xy in decision.obs.prior.predictions_xy:
            centre = decision.obs.internal.world_to_float_cell(xy)
            scores = alc_disk_map(canvas.mapped.shape, canvas.offset, centre, canvas.resolution_m)
            if not scores.any():
                continue  # the disk lies outside the map: f_ALC would see an empty input
            p = np.asarray(self.model.predict_cell(scores, canvas.mapped, decision.resolution_m), dtype=np.float64) + canvas.offset
            if in_map(decision, p) and (best is None or np.hypot(*(p - robot)) < np.hypot(*(best - robot))):
                best = p
        return best, ({} if best is None else {"p_ALC": _xy(decision, best)})

    def choose(self, decision: Decision) -> Choice:
        return snapped_choice(decision, *self.point(decision))


class Alcon(Planner):
    """``alcon``: the K-weighted fusion of ``on`` and ``alc`` (paper §Integrating, SPEC §11).

    The w_ALC rule is resolved when the planner is built (:func:`~alcon.learning.fusion.resolve_fusion`):
    the default inverse-variance rule reads the shipped calibration, and without a usable one the
    planner runs ``linear`` (``self.fusion.rule`` says which). w_ALC is fixed per episode from the
    smallest candidate K.
    """

    def __init__(self, on: LearnedOn | None = None, alc: LearnedAlc | None = None, fusion: FusionConfig = FusionConfig(),
                 name: str = "alcon"):
        self.on = on if on is not None else LearnedOn()
        self.alc = alc if alc is not None else LearnedAlc()
        self.resolved = resolve_fusion(fusion)
        """The rule that runs, its calibration and whether it is a fallback."""
        self.fusion = self.resolved.config
        self.name = name

    def reset(self, obs: Observation, rng: np.random.Generator) -> None:
        super().reset(obs, rng)
        self.on.reset(obs, rng)
        self.alc.reset(obs, rng)
        self.w_alc = float(self.resolved.w_alc(min(obs.prior.k_m)))

    def score_map(self, obs: Observation) -> NDArray[np.uint8]:
        return self.on.score_map(obs)

    def choose(self, decision: Decision) -> Choice:
        p_on, on_points = self.on.point(decision)
        p_alc, alc_points = self.alc.point(decision)
        p = fuse(p_on, p_alc, self.w_alc, in_map(decision, p_on), in_map(decision, p_alc))
        points = {**on_points, **alc_points}
        if p is not None:
            points["p"] = _xy(decision, p)
        return snapped_choice(decision, p, points)
