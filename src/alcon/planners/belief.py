"""``alcon+``: belief-aware ALCON (SPEC §12) [beyond].

A belief over the PVP's true position, in the internal map's frame:

* **prior**: for each candidate, a disk of radius K around its predicted PVP. Cells the prior map
  or the internal map calls free weigh 1, unseen cells the prior calls blocked
  ``unknown_weight`` (the prior is drifted), cells neither map has seen ``outside_weight``, cells
  known to be blocked 0;
* **negative information**: the PVP sees its landmark within the recognition radius (1.6 m), and
  a landmark seen from r metres is detected (and approached) with a probability that falls with r,
  or recognised outright within 1.6 m (SPEC §3). So a mapped PVP cell keeps only the share of the
  possible landmark cells around it (obstacles, and unknown cells at the mapped area's edge) that
  could still have gone unnoticed, from the closest distance each was seen
  (``Observation.view_distance_m``). [ours] The chance of detection from r is the robot's own
  detection model (:class:`~alcon.sim.robot.RobotModel`), not a separate guess: one view of the
  whole landmark, averaged over the model's per-episode detectability factor (the planner does
  not know it) and over the landmark's size, which is the object table's footprint of the target
  label (:func:`alcon.world.object_table.load_object_table`), or, for a label the table lacks,
  every table footprint alike; with several candidates, the mean over their landmarks;
* **semantic likelihood**: the TFP score map, blurred over 2 m, multiplies the weight by
  ``1 + semantic_gain · score/255``.

The subgoal is the candidate with the most belief mass per metre of cost. Candidates are

* every reachable frontier cell: a PVP hypothesis is reached through it at the geodesic cost to
  it, weighted by ``distance_weight``, plus the straight line on;
* [ours] *visits*: mapped cells of the disk next to landmark cells that could still be
  unnoticed (the 40° view misses much of what the robot passes). A visit is worth the unnoticed
  landmark mass that one 40° view from it, within 1.6 m, takes in, and the robot looks that way.

Hysteresis keeps the current goal unless another is better by more than 10%. A prior-consistency
monitor declares the prior failed when the disk keeps less than 5% of its initial mass (before the
semantic factor) while no target is seen, and hands over to the ON planner (recovery, SPEC §4.7).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray
from scipy import fft as sp_fft
from scipy.spatial import cKDTree

from alcon.planners.base import NOTHING, BeliefView, Choice, Planner
from alcon.planners.learned import window_with_disks
from alcon.planning.decision import Decision, Subgoal
from alcon.semantics.score_map import draw_disk
from alcon.sim.observation import Observation
from alcon.sim.odometry import CHI2_2DOF_95
from alcon.sim.robot import RobotModel
from alcon.world.grid import FREE, UNKNOWN
from alcon.world.object_table import load_object_table
from alcon.world.traversability import clearance_m, dilate_square

ScoreFn = Callable[[Observation], NDArray[np.uint8]]
"""Returns the TFP score map over the whole internal grid (drawing the episode's score noise)."""


@dataclass(frozen=True)
class BeliefConfig:
    """Parameters of ``alcon+`` [beyond]."""

    unknown_weight: float = 0.6
    """Prior weight of a disk cell the internal map has not seen and the prior calls blocked."""
    outside_weight: float = 0.05
    """Prior weight of a disk cell neither map has seen: the prior's unknown is outside the building."""
    seen_discount: float = 0.99
    """How much a fully inspected, landmark-free neighbourhood lowers a PVP cell's weight."""
    semantic_gain: float = 2.0
    """Weight multiplier per unit of blurred TFP score."""
    semantic_blur_m: float = 2.0
    """Radius over which a semantic score supports nearby cells."""
    hysteresis: float = 0.1
    """Keep the current goal unless its value falls more than this fraction below the best."""
    failure_mass: float = 0.05
    """The prior fails when its mass falls below this share of the initial mass."""
    min_move_m: float = 0.5
    """A goal must be at least this far away: a view from where the robot stands adds little.
    [ours] 0.5 m gave 0.005 more SPL than 1 m on development seeds 22 and 23, at the price of a
    few more episodes that run out of decisions while creeping along a frontier."""
    cost_offset_m: float = 1.0
    """Added to every cost, so that goals next to the robot are not valued without bound."""
    distance_weight: float = 0.5
    """Weight of the geodesic cost to a frontier against the straight line on from it. [ours] With
    weight 1 (the oracle's cost), re-chosen at every decision, the robot drifts to cheap nearby
    frontiers; below 1 it keeps heading for the belief, as ``alc``'s snap to the frontier cell
    nearest its point does (weight 0). 0.5 and 0.75 tied best of 0.25, 0.5, 0.75 and 1 on
    development seeds 22 and 23."""
    block_m: float = 0.3
    """PVP hypotheses are summed into blocks, and visit goals spaced, this far apart."""
    tried_radius_cells: float = 5.0
    """Visit goals are not set again within this many cells of a reached one that did not help."""
    visit_progress: float = 0.01
    """A visit helped when it lowered the belief mass by at least this share."""
    gaussian_k: bool = False
    """Where the prior says K is a covariance's 95% radius (:attr:`~alcon.sim.prior.Prior.k_error`
    ``gaussian``: the mapped model), weigh each disk by that Gaussian, sigma = K / sqrt(5.991),
    instead of uniformly. [ours] A uniform disk puts the median error at 0.71 K; on the mapped
    LD-ALC priors it is 0.33 K (83 episodes, development seed 4242: K holds the largest axis).
    Off in ``alcon+``, whose rows stay as they were; on in ``alcon+reg``."""


def _disk(radius_cells: float) -> NDArray[np.float64]:
    r = int(math.ceil(radius_cells))
    dr, dc = np.mgrid[-r : r + 1, -r : r + 1]
    return (np.hypot(dr, dc) <= radius_cells).astype(float)


@njit(cache=True, nogil=True)
def _closed_pockets(
    cells: NDArray[np.uint8], free: int, unknown: int, r0: int, r1: int, c0: int, c1: int
) -> NDArray[np.bool_]:  # pragma: no cover - compiled
    """Which cells of the window ``[r0:r1, c0:c1]`` of ``cells`` are unknown and 4-connected, through
    unknown cells, to no unknown cell that is on the edge of ``cells`` or 8-adjacent to a free cell.

    Each search from the window stops at the first such cell, or at a cell already known to reach
    one, so only pockets that are really closed (small, in practice) are explored whole.
    """
    rows, cols = cells.shape
    state = np.zeros((rows, cols), np.int8)  # 0 unseen, 1 reaches the edge, 2 closed, 3 queued
    queue = np.empty(rows * cols, np.int64)
    for sr in range(r0, r1):
        for sc in range(c0, c1):
            if cells[sr, sc] != unknown or state[sr, sc] != 0:
                continue
            state[sr, sc] = 3
            queue[0] = sr * cols + sc
            n, head, reaches = 1, 0, False
            while head < n and not reaches:
                r, c = queue[head] // cols, queue[head] % cols
                head += 1
                if r == 0 or c == 0 or r == rows - 1 or c == cols - 1:
                    reaches = True
                    break
                for dr in range(-1, 2):
                    for dc in range(-1, 2):
                        if cells[r + dr, c + dc] == free:
                            reaches = True
                for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                    rr, cc = r + dr, c + dc
                    if cells[rr, cc] == unknown:
                        if state[rr, cc] == 1:
                            reaches = True
                        elif state[rr, cc] == 0:
                            state[rr, cc] = 3
                            queue[n] = rr * cols + cc
                            n += 1
            mark = 1 if reaches else 2
            for i in range(n):
                state[queue[i] // cols, queue[i] % cols] = mark
    return state[r0:r1, c0:c1] == 2


@njit(cache=True, nogil=True)
def _block_sum(a: NDArray[np.float64], lo: int, n: int) -> float:  # pragma: no cover - compiled
    """``a[lo:lo + n].sum()`` for ``n <= 128`` in numpy's order: eight running sums, then the rest."""
    res = 0.0
    if n < 8:
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, nogil=True)
def _pairwise_sum(a: NDArray[np.float64]) -> float:  # pragma: no cover - compiled
    """``a.sum()`` in numpy's own order: blocks of at most 128 (:func:`_block_sum`), longer runs split
    in halves (a multiple of 8 on the left) and added left + right. The recursion is unrolled into a
    stack: numba's cache cannot reload a recursive function."""
    los = np.empty(64, np.int64)
    ns = np.empty(64, np.int64)
    stage = np.zeros(64, np.int64)
    vals = np.empty(64)
    top, nv = 0, 0
    los[0], ns[0] = 0, a.shape[0]
    while top >= 0:
        lo, n = los[top], ns[top]
        if n <= 128:
            vals[nv] = _block_sum(a, lo, n)
            nv += 1
            top -= 1
            continue
        half = n // 2
        half -= half % 8
        if stage[top] < 2:
            child_lo, child_n = (lo, half) if stage[top] == 0 else (lo + half, n - half)
            stage[top] += 1
            top += 1
            los[top], ns[top], stage[top] = child_lo, child_n, 0
        else:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
            top -= 1
    return float(vals[0])


@njit(cache=True, nogil=True, error_model="numpy")  # no zero-division branch: the row loop vectorises
def belief_value(
    goals: NDArray[np.int64], centres: NDArray[np.float64], mass: NDArray[np.float64], cost_m: NDArray[np.float64],
    resolution_m: float,
) -> NDArray[np.float64]:  # pragma: no cover - compiled
    """``sum_h mass[h] / (cost_m[g] + |goals[g] - centres[h]| * resolution_m)`` for each goal ``g``.

    The goals-by-hypotheses matrix is never built: a row at a time, summed as numpy sums it (the
    rows of the paper protocol stay identical). The distance is the square root of the exact sum of
    squares (offsets are multiples of half a cell): a third of ``hypot``'s cost, within one ulp of it.
    """
    out = np.empty(goals.shape[0])
    row = np.empty(centres.shape[0])
    for g in range(goals.shape[0]):
        gr, gc, cost = float(goals[g, 0]), float(goals[g, 1]), cost_m[g]
        for h in range(centres.shape[0]):
            dr = gr - centres[h, 0]
            dc = gc - centres[h, 1]
            row[h] = mass[h] / (cost + math.sqrt(dr * dr + dc * dc) * resolution_m)
        out[g] = _pairwise_sum(row)
    return out


def _conv(a: NDArray[np.float64], radius_cells: float) -> NDArray[np.float64]:
    """``a`` convolved with :func:`_disk` of ``radius_cells`` ("same" size): the arithmetic of
    ``scipy.signal.fftconvolve``, bit for bit, with the disk's spectrum computed once per size."""
    r = int(math.ceil(radius_cells))
    shape = (a.shape[0] + 2 * r, a.shape[1] + 2 * r)
    fshape = (sp_fft.next_fast_len(shape[0], True), sp_fft.next_fast_len(shape[1], True))
    full = sp_fft.irfftn(sp_fft.rfftn(a, fshape) * _disk_spectrum(radius_cells, fshape), fshape)
    # FFT round-off leaves tiny negatives where the input is 0.
    return np.maximum(full[r : r + a.shape[0], r : r + a.shape[1]], 0.0)


@lru_cache(maxsize=32)
def _disk_spectrum(radius_cells: float, fshape: tuple[int, int]) -> NDArray[np.complex128]:
    spectrum: NDArray[np.complex128] = sp_fft.rfftn(_disk(radius_cells), fshape)
    return spectrum


DETECTION_TABLE_STEP_M: float = 0.01
"""Spacing of the tabulated landmark detection probability; interpolating in it is off by under 1e-5."""


def landmark_detection_probability(robot: RobotModel, labels: Sequence[str], distance_m: ArrayLike) -> NDArray[np.float64]:
    """Chance that one view from ``distance_m`` detects the landmark of candidates with ``labels``.

    [ours] The robot's detection model for a wholly visible object of unknown detectability
    (:meth:`RobotModel.expected_detection_probability`), its size the object table's footprint of
    the label, or every table footprint alike for a label the table lacks (and for no label); the
    mean over the candidates. Derived from the model and the packaged table, tuned on nothing.
    """
    footprints = {t.label: t.size_xy_m for t in load_object_table()}
    every = np.array([math.hypot(*size) for size in footprints.values()])
    dist = np.asarray(distance_m, dtype=np.float64)
    total = np.zeros(dist.shape)
    for label in labels or ("",):
        diags = np.array([math.hypot(*footprints[label])]) if label in footprints else every
        total += robot.expected_detection_probability(diags[:, None], dist.reshape(1, -1)).mean(axis=0).reshape(dist.shape)
    return total / max(len(labels), 1)


@lru_cache(maxsize=64)
def _detection_table(robot: RobotModel, labels: tuple[str, ...]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`landmark_detection_probability` from the recognition radius to the FOV range, every
    :data:`DETECTION_TABLE_STEP_M`: ``(distances_m, probabilities)``."""
    near, far = robot.recognition_radius_m, robot.fov.range_m
    distance_m = np.linspace(near, far, max(2, int(round((far - near) / DETECTION_TABLE_STEP_M)) + 1))
    return distance_m, landmark_detection_probability(robot, labels, distance_m)


class BeliefPlanner(Planner):
    """``alcon+``: frontier choice by reachable belief mass per metre, with prior-failure recovery."""

    name = "alcon+"

    def __init__(
        self, fallback: Planner, score_fn: ScoreFn | None = None, config: BeliefConfig = BeliefConfig(),
        robot: RobotModel = RobotModel(),
    ):
        self.fallback = fallback
        self.score_fn = score_fn
        self.config = config
        self.robot = robot
        """The robot model: recognition radius, FOV and detection model of the negative information."""
        self._labels: tuple[str, ...] = ()

    def reset(self, obs: Observation, rng: np.random.Generator) -> None:
        super().reset(obs, rng)
        self.fallback.reset(obs, rng)
        self._labels = tuple(obs.target_labels)
        self.prior_failed = False
        self._initial_mass: float | None = None
        self._goal: tuple[int, int] | None = None
        self._inspecting = False
        self._mass_before_visit = 0.0
        self._tried = np.zeros((0, 2), dtype=np.int64)
        self.belief: NDArray[np.float64] | None = None
        """The belief window of the last decision (see :meth:`update_belief`)."""
        self.target_belief: NDArray[np.float64] | None = None
        self.belief_offset = np.zeros(2, dtype=np.int64)

    def miss_probability(self, view_distance_m: NDArray[np.float64]) -> NDArray[np.float64]:
        """Chance that a landmark on a cell seen from this distance went unnoticed.

        0 within the recognition radius; beyond it, 1 minus :func:`landmark_detection_probability`
        for the episode's target labels (interpolated in its table); 1 where never seen.
        """
        distance_m, p_detect = _detection_table(self.robot, self._labels)
        d = np.asarray(view_distance_m, dtype=np.float64)
        return np.where(d <= self.robot.recognition_radius_m, 0.0,
                        np.where(np.isfinite(d), 1.0 - np.interp(d, distance_m, p_detect), 1.0))

    def update_belief(self, decision: Decision) -> NDArray[np.float64]:
        """Recompute the PVP belief over its window; returns it (also kept as ``self.belief``).

        Also keeps ``self.target_belief``: each PVP cell's mass spread over the cells within the
        recognition radius of it that could hold its landmark unnoticed, in proportion to that chance.
        """
        c = self.config
        obs = decision.obs
        res = decision.resolution_m
        # Unknown pockets are judged over the known area and every prior disk; the belief itself
        # lives in the disks, so the rest is computed on their bounding box grown by the reach of
        # the recognition kernel, with hypothesis blocks aligned as over the whole area.
        lo, hi = window_with_disks(decision, list(obs.prior.k_m))
        kernel_cells = self.robot.recognition_radius_m / res
        reach = int(math.ceil(kernel_cells)) + 1
        d_lo, d_hi = window_with_disks(decision, [max(k, res) for k in obs.prior.k_m], known=False)
        block = max(1, int(round(c.block_m / res)))
        sub_lo = lo + (np.maximum(d_lo - reach, lo) - lo) // block * block
        sub_hi = np.maximum(np.minimum(d_hi + reach, hi), sub_lo)
        sub = (slice(sub_lo[0], sub_hi[0]), slice(sub_lo[1], sub_hi[1]))
        inner = (slice(sub_lo[0] - lo[0], sub_hi[0] - lo[0]), slice(sub_lo[1] - lo[1], sub_hi[1] - lo[1]))
        whole = np.ascontiguousarray(obs.internal.cells[lo[0] : hi[0], lo[1] : hi[1]])
        # Unknown cells at the mapped area's edge; pockets of unknown that touch none of them
        # (nor the area's edge) are the insides of walls and furniture: no PVP there.
        (i0, i1), (j0, j1) = (inner[0].start, inner[0].stop), (inner[1].start, inner[1].stop)
        closed = _closed_pockets(whole, FREE, UNKNOWN, i0, i1, j0, j1)
        a0, b0 = max(i0 - 1, 0), max(j0 - 1, 0)  # one cell more around: an edge cell's free neighbour
        around = whole[a0 : i1 + 1, b0 : j1 + 1]
        edge = ((around == UNKNOWN) & dilate_square(around == FREE, 1))[i0 - a0 : i1 - a0, j0 - b0 : j1 - b0]
        cells = whole[inner]
        prior_cells = obs.prior.grid.cells[sub]
        rr, cc = np.mgrid[sub]
        xy = obs.internal.cell_to_world(np.stack([rr, cc], axis=-1))
        disk = np.zeros(cells.shape, dtype=bool)
        gaussian = c.gaussian_k and obs.prior.k_error == "gaussian"
        shape = np.zeros(cells.shape) if gaussian else None
        for (px, py), k in zip(obs.prior.predictions_xy, obs.prior.k_m, strict=True):
            r_m = np.hypot(xy[..., 0] - px, xy[..., 1] - py)
            inside = r_m <= max(k, res)
            disk |= inside
            if shape is not None:  # the nearest prediction's density, where disks overlap
                shape = np.maximum(shape, np.where(inside, np.exp(-0.5 * CHI2_2DOF_95 * (r_m / max(k, res)) ** 2), 0.0))
        known_free = cells == FREE
        unknown = cells == UNKNOWN
        occupied = ~known_free & ~unknown
        # A PVP is a traversable cell: none on or next to a known obstacle.
        blocked = clearance_m(occupied, res) < self.robot.radius_m
        weight = np.select(
            [blocked, known_free | (prior_cells == FREE), prior_cells == UNKNOWN],
            [0.0, 1.0, c.outside_weight], c.unknown_weight,
        ) * (disk if shape is None else shape)
        weight[closed] = 0.0
        if self._initial_mass is None:
            self._initial_mass = float(weight.sum())
        # Negative information: a landmark seen from r metres without being detected or
        # recognised is unlikely, the more so the closer r (SPEC §3). A PVP cell keeps the
        # share of the landmark's possible cells around it that could still hide it unnoticed.
        # Only a PVP cell the robot has mapped is judged: its landmark must be one of the
        # obstacles around it, or lie in unknown space right at the mapped area's edge (deeper
        # unknown cells are inside walls, or beyond them).
        holder = occupied | edge
        unnoticed = holder * self.miss_probability(obs.view_distance_m[sub])
        n_holder = _conv(holder.astype(float), kernel_cells)
        n_unnoticed = _conv(unnoticed, kernel_cells)
        share = np.divide(n_unnoticed, n_holder, out=np.zeros_like(n_unnoticed), where=n_holder > 0.5)
        weight *= np.where(known_free, 1.0 - c.seen_discount * (1.0 - np.clip(share, 0.0, 1.0)), 1.0)
        self.evidence_mass = float(weight.sum())
        if self.score_fn is not None:
            # Scores are a few points: max-composite one disk per point instead of a
            # maximum filter, from every point of the area whose disk reaches the belief.
            blur = int(math.ceil(c.semantic_blur_m / res)) + 1
            s_lo, s_hi = np.maximum(sub_lo - blur, lo), np.minimum(sub_hi + blur, hi)
            scores = self.score_fn(obs)[s_lo[0] : s_hi[0], s_lo[1] : s_hi[1]]
            if scores.any():
                blurred = np.zeros(scores.shape, dtype=np.uint8)
                for rc in np.argwhere(scores > 0):
                    draw_disk(blurred, rc, c.semantic_blur_m / res, int(scores[rc[0], rc[1]]))
                at = sub_lo - s_lo
                weight *= 1.0 + c.semantic_gain * blurred[at[0] : at[0] + weight.shape[0], at[1] : at[1] + weight.shape[1]] / 255.0
        spread = np.divide(weight, n_unnoticed, out=np.zeros_like(weight), where=n_unnoticed > 0.5)
        self.target_belief = unnoticed * _conv(spread, kernel_cells)
        self.belief, self.belief_offset = weight, sub_lo
        return weight

    def score_map(self, obs: Observation) -> NDArray[np.uint8] | None:
        return self.fallback.score_map(obs)

    def _recovery(self, decision: Decision) -> Choice:
        choice = self.fallback.choose(decision)
        return choice if choice.subgoal is None else replace(choice, reason="recovery")

    def choose(self, decision: Decision) -> Choice:
        if self.prior_failed:
            return self._recovery(decision)
        c = self.config
        self.update_belief(decision)
        if self._initial_mass and self.evidence_mass < c.failure_mass * self._initial_mass:
            self.prior_failed = True
            return self._recovery(decision)
        if self._inspecting and self._goal is not None and np.abs(np.subtract(decision.obs.cell, self._goal)).max() <= 2:
            # A visit that resolved next to nothing (a wall between) is not set again.
            if self.evidence_mass > (1.0 - c.visit_progress) * self._mass_before_visit:
                self._tried = np.vstack([self._tried, self._goal])
        frontier_cells, frontier_m = self._frontier_candidates(decision)
        visit_cells, visit_m = self._visit_candidates(decision)
        goals = np.concatenate([frontier_cells, visit_cells])
        if not len(goals):
            return NOTHING
        assert self.belief is not None and self.target_belief is not None
        rows, cols = np.nonzero(self.target_belief)
        gain, look_rad = best_views(
            visit_cells, np.stack([rows, cols], axis=-1) + self.belief_offset, self.target_belief[rows, cols],
            self.robot.recognition_radius_m / decision.resolution_m, self.robot.fov.fov_deg,
        )
        value = np.concatenate([self._value(decision, frontier_cells, frontier_m), gain / (visit_m + c.cost_offset_m)])
        best = int(np.argmax(value))
        if self._goal is not None:
            keep = np.flatnonzero((goals == self._goal).all(axis=1))
            if len(keep) and value[keep[0]] >= (1.0 - c.hysteresis) * value[best]:
                best = int(keep[0])
        self._goal = (int(goals[best, 0]), int(goals[best, 1]))
        self._inspecting = best >= len(frontier_cells)
        self._mass_before_visit = self.evidence_mass
        view = BeliefView(self.belief, (int(self.belief_offset[0]), int(self.belief_offset[1])))
        if not self._inspecting:
            return Choice(Subgoal(self._goal), "belief", belief=view)
        x, y = decision.obs.internal.cell_to_world(goals[best])
        heading = look_rad[best - len(frontier_cells)]
        return Choice(Subgoal(self._goal, (float(x + math.cos(heading)), float(y + math.sin(heading)))), "belief", belief=view)

    def _hypotheses(self, res: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The belief summed into blocks of ``block_m``: block centres (full-grid cells) and masses."""
        assert self.belief is not None
        b = max(1, int(round(self.config.block_m / res)))
        h, w = self.belief.shape
        padded = np.zeros((-(-h // b) * b, -(-w // b) * b))
        padded[:h, :w] = self.belief
        blocks = padded.reshape(padded.shape[0] // b, b, padded.shape[1] // b, b).sum(axis=(1, 3))
        rows, cols = np.nonzero(blocks)
        centres = (np.stack([rows, cols], axis=-1) * b + (b - 1) / 2.0 + self.belief_offset).astype(np.float64, copy=False)
        masses: NDArray[np.float64] = blocks[rows, cols]
        return centres, masses

    def _value(self, decision: Decision, goals: NDArray[np.int64], dist_m: NDArray[np.float64]) -> NDArray[np.float64]:
        """Belief mass per metre of cost: ``sum_p b(p) / (w d(g) + |g - p| + 1 m)`` for each
        frontier cell ``g``, with ``w`` the ``distance_weight``.

        A hypothesis is reached through ``g`` at the geodesic cost to ``g`` plus the straight
        line on (the oracle's rule), so a concentrated belief leads toward it and a broad one
        favours cheap goals next to much mass.
        """
        c = self.config
        res = decision.resolution_m
        centres, mass = self._hypotheses(res)
        cost_m = c.distance_weight * dist_m + c.cost_offset_m
        if not len(mass):
            return 1.0 / cost_m
        return belief_value(goals, centres, mass, cost_m, res)

    def _frontier_candidates(self, decision: Decision) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Every reachable frontier cell at least ``min_move_m`` away, and its geodesic distance.

        [ours] Cells, not one goal per cluster: a corridor's frontier is one long cluster whose
        centre may lie far from the end that leads to the belief. When every cell is too near,
        the clusters' goals.
        """
        frontiers = decision.frontiers
        if not frontiers:
            return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
        cells = np.concatenate([f.cells for f in frontiers])
        dist = decision.distance_m(cells)
        ok = np.isfinite(dist) & (dist >= self.config.min_move_m)
        if ok.any():
            return cells[ok], dist[ok]
        return np.array([f.goal for f in frontiers], dtype=np.int64), np.array([f.distance_m for f in frontiers])

    def _visit_candidates(self, decision: Decision) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Reachable known-free cells, on a ``block_m`` lattice, that may be the PVP and have
        possibly unnoticed landmark cells within the recognition radius: going there and looking at
        them is a goal of its own [ours] (the oracle, too, goes to a reachable PVP directly)."""
        assert self.belief is not None and self.target_belief is not None
        c = self.config
        step = max(1, int(round(c.block_m / decision.resolution_m)))
        # A visit needs belief, so only the belief window, within the decision's, can hold one.
        lo = np.maximum(self.belief_offset, decision.offset)
        hi = np.minimum(self.belief_offset + self.belief.shape, decision.offset + decision.cells.shape)
        (r0, c0), (r1, c1) = lo - decision.offset, np.maximum(hi, lo) - decision.offset
        dist = decision.field.distance_m[r0:r1, c0:c1]
        ok = (decision.cells[r0:r1, c0:c1] == FREE) & np.isfinite(dist) & (dist >= c.min_move_m)
        lattice = np.zeros_like(ok)
        lattice[(np.arange(ok.shape[0]) + lo[0]) % step == 0] = True
        lattice[:, (np.arange(ok.shape[1]) + lo[1]) % step != 0] = False
        local = np.argwhere(ok & lattice)
        cells = local + lo
        keep = self._at(self.belief, cells) > 0
        keep &= self._at(_conv(self.target_belief, self.robot.recognition_radius_m / decision.resolution_m), cells) > 0
        if len(self._tried):
            d2 = ((cells[:, None, :] - self._tried[None, :, :]) ** 2).sum(-1).min(axis=1)
            keep &= d2 > c.tried_radius_cells**2
        return cells[keep], dist[local[keep, 0], local[keep, 1]]

    def _at(self, field: NDArray[np.float64], cells: NDArray[np.int64]) -> NDArray[np.float64]:
        """``field`` (belief window) at full-grid ``cells``; 0 outside the window."""
        local = cells - self.belief_offset
        inside = (local >= 0).all(axis=1) & (local < field.shape).all(axis=1)
        out = np.zeros(len(cells))
        out[inside] = field[local[inside, 0], local[inside, 1]]
        return out


def best_views(
    cells: NDArray[np.int64], landmarks: NDArray[np.int64], mass: NDArray[np.float64], radius_cells: float,
    fov_deg: float, bins: int = 36,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """For each viewpoint cell, the most landmark mass within ``radius_cells`` that one view of
    ``fov_deg`` takes in, and the direction to look (radians; 0 toward +col, pi/2 toward +row).

    Directions are binned into ``bins`` sectors and a view spans ``fov_deg`` of them; it looks
    at the middle of what it takes in, so that all of it lies within the view's half-angle.
    Occlusion is not modelled: a view blocked by a wall shows up as a visit that resolved
    nothing, which is not repeated.
    """
    gain = np.zeros(len(cells))
    look_rad = np.zeros(len(cells))
    if not len(cells) or not len(landmarks):
        return gain, look_rad
    pairs = cKDTree(cells).sparse_distance_matrix(cKDTree(landmarks), radius_cells, output_type="ndarray")
    i, j = pairs["i"], pairs["j"]
    if not len(i):
        return gain, look_rad
    angle = np.arctan2(landmarks[j, 0] - cells[i, 0], landmarks[j, 1] - cells[i, 1])
    sector = np.floor((angle + math.pi) / (2 * math.pi) * bins).astype(np.int64) % bins
    per_sector = np.bincount(i * bins + sector, weights=mass[j], minlength=len(cells) * bins).reshape(len(cells), bins)
    width = max(1, int(round(fov_deg / (360.0 / bins))))
    views = per_sector.copy()  # views[:, s] spans sectors s .. s+width-1
    for k in range(1, width):
        views += np.roll(per_sector, -k, axis=1)
    first = np.argmax(views, axis=1)
    gain = views[np.arange(len(cells)), first]
    inside = (sector - first[i]) % bins < width
    start = first * (2 * math.pi / bins) - math.pi
    rel = (angle[inside] - start[i[inside]]) % (2 * math.pi)  # within [0, fov) of the view's first sector
    lo = np.full(len(cells), 2 * math.pi)
    hi = np.zeros(len(cells))
    np.minimum.at(lo, i[inside], rel)
    np.maximum.at(hi, i[inside], rel)
    look_rad = np.where(gain > 0, start + (lo + hi) / 2, 0.0)
    return gain, (look_rad + math.pi) % (2 * math.pi) - math.pi
