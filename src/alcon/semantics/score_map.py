"""Score maps: the TFP score map (SPEC §8) and the ON score map made from it (SPEC §9).

Both are single-channel ``uint8`` grids with the shape and frame of the internal map (0.1 m cells,
row 0 at min y).

- **TFP score map [paper].** Each detected object or room cue puts ``255·max(0, sim(label,
  target))`` on the cell holding its centre (a room cue's centre is the centroid of what has been
  seen of the room). With several candidate PVPs (multi-PVP) ``sim`` is the maximum over the target
  labels. **[ours]** Cues falling on one cell are *max-composited*, not summed: a cell's value stays
  "255 × the similarity of the best cue there", so clutter (a shelf, a lamp and a bin, each at
  sim ≈ 0.4) cannot add up to a cue stronger than the one related object; and it matches how the ON
  training maps composite their disks. Centres outside the grid are dropped.
- **Score noise [ours].** Per episode, each detection (``(kind, source_id)``) gets one Gaussian
  offset on its similarity, drawn from the planner's stream the first time it is seen and kept for
  the rest of the episode (an uncertain detector's confidence, not a per-step flicker): σ =
  :data:`SIM_NOISE_SIGMA` = 0.02 in cosine units, ≈ 5 of 255 score levels — a fifth of the typical
  gap between an unrelated (≈ 0.4) and a related (≈ 0.5–0.8) cue for MiniLM. Noisy similarities are
  clipped to [0, 1].
- **ON score map [paper].** The top-3 positions of the TFP score map, with disks of radius
  r′ = 2 m of values 255, 150, 50 drawn on them, max-composited in that order so the top disk is
  never covered; everything else 0. A disk is the cells whose centre lies within r′ of the position
  cell's centre (π·20² ≈ 1257 cells at 0.1 m). **[ours]** The positions are picked greedily by
  score, skipping any cell within ``min_separation_m`` = 1 m of one already picked (the training
  maps of :mod:`alcon.learning.synthetic` have their centres ≥ 1 m apart; without it, two cues a
  cell apart would spend two of the three disks on one place). Ties go to the lower flat index.
  Fewer than three positive cells give fewer disks; an all-zero map gives an all-zero map.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alcon.sim.detection import Detection
from alcon.world.grid import GridFrame

SCORE_MAX: int = 255
"""Score of a cue with similarity 1."""
SIM_NOISE_SIGMA: float = 0.02
"""Default per-episode, per-detection Gaussian offset on the similarity (cosine units)."""
DISK_RADIUS_M: float = 2.0
"""r′: the radius of every score-map disk, the ON map's three and the ALC map's one [paper]."""
ON_VALUES: tuple[int, ...] = (255, 150, 50)
"""Disk values of the ON score map, top first [paper]."""
ON_MIN_SEPARATION_M: float = 1.0
"""Least distance between two of the top positions [ours]."""


# --------------------------------------------------------------------------- similarities of cues


def target_similarity(labels: Sequence[str], target_labels: Sequence[str], similarity: Any) -> NDArray[np.float64]:
    """``max_t sim(label, t)`` for each label (multi-PVP: the best of the candidate targets)."""
    labels = list(labels)
    if not labels:
        return np.zeros(0)
    targets = list(dict.fromkeys(target_labels))
    if not targets:
        return np.zeros(len(labels))
    distinct = list(dict.fromkeys(labels))
    per = np.max(np.stack([np.asarray(similarity.sim(distinct, t), dtype=np.float64) for t in targets]), axis=0)
    lookup = dict(zip(distinct, per, strict=True))
    return np.array([lookup[lab] for lab in labels], dtype=np.float64)


class ScoreNoise:
    """One Gaussian offset per detection and episode, drawn on first sight (σ in cosine units)."""

    def __init__(self, rng: np.random.Generator | None, sigma: float = SIM_NOISE_SIGMA):
        self.rng = rng
        self.sigma = float(sigma)
        self._offsets: dict[Hashable, float] = {}

    def offsets(self, keys: Iterable[Hashable]) -> NDArray[np.float64]:
        keys = list(keys)
        if self.sigma <= 0 or self.rng is None:
            return np.zeros(len(keys))
        for k in keys:
            if k not in self._offsets:
                self._offsets[k] = float(self.rng.normal(0.0, self.sigma))
        return np.array([self._offsets[k] for k in keys], dtype=np.float64)

    def apply(self, detections: Sequence[Detection], sims: ArrayLike) -> NDArray[np.float64]:
        """``clip(sim + offset, 0, 1)`` for each detection."""
        s = np.asarray(sims, dtype=np.float64) + self.offsets((d.kind, d.source_id) for d in detections)
        return np.clip(s, 0.0, 1.0)


def cue_similarities(
    detections: Sequence[Detection],
    target_labels: Sequence[str],
    similarity: Any,
    noise: ScoreNoise | None = None,
) -> NDArray[np.float64]:
    """Similarity of each detection to the target(s), with the episode's noise, in [0, 1]."""
    sims = target_similarity([d.label for d in detections], target_labels, similarity)
    if noise is not None:
        return noise.apply(detections, sims)
    return np.clip(sims, 0.0, 1.0)


# --------------------------------------------------------------------------- the TFP score map


def scores_from_similarity(sims: ArrayLike) -> NDArray[np.uint8]:
    """``round(255·clip(sim, 0, 1))``."""
    return np.rint(SCORE_MAX * np.clip(np.asarray(sims, dtype=np.float64), 0.0, 1.0)).astype(np.uint8)


def point_score_map(frame: GridFrame, centers_xy: ArrayLike, sims: ArrayLike) -> NDArray[np.uint8]:
    """A ``frame.shape`` uint8 map with ``255·max(0, sim)`` max-composited at each centre's cell."""
    out = np.zeros(frame.shape, np.uint8)
    xy = np.asarray(centers_xy, dtype=np.float64).reshape(-1, 2)
    if len(xy) == 0:
        return out
    cells = frame.world_to_cell(xy)
    values = scores_from_similarity(sims).reshape(-1)
    inside = frame.contains(cells)
    cells, values = cells[inside], values[inside]
    np.maximum.at(out, (cells[:, 0], cells[:, 1]), values)
    return out


def tfp_score_map(
    frame: GridFrame,
    detections: Sequence[Detection],
    target_labels: Sequence[str],
    similarity: Any,
    noise: ScoreNoise | None = None,
) -> NDArray[np.uint8]:
    """The TFP score map of a set of detections (SPEC §8), in ``frame`` (the internal map's)."""
    if not detections:
        return np.zeros(frame.shape, np.uint8)
    sims = cue_similarities(detections, target_labels, similarity, noise)
    return point_score_map(frame, [d.center_xy for d in detections], sims)


# --------------------------------------------------------------------------- the ON score map


def top_positions(
    scores: ArrayLike,
    k: int = 3,
    min_separation_m: float = ON_MIN_SEPARATION_M,
    resolution_m: float = 0.1,
) -> NDArray[np.int64]:
    """Up to ``k`` cells ``(row, col)`` of highest positive score, at least ``min_separation_m`` apart."""
    arr = np.asarray(scores)
    flat = np.flatnonzero(arr > 0)
    if len(flat) == 0 or k <= 0:
        return np.zeros((0, 2), np.int64)
    order = flat[np.lexsort((flat, -arr.ravel()[flat].astype(np.float64)))]
    sep2 = (min_separation_m / resolution_m) ** 2
    picked: list[tuple[int, int]] = []
    for idx in order:
        r, c = divmod(int(idx), arr.shape[1])
        if all((r - pr) ** 2 + (c - pc) ** 2 >= sep2 for pr, pc in picked):
            picked.append((r, c))
            if len(picked) == k:
                break
    return np.array(picked, dtype=np.int64).reshape(-1, 2)


def draw_disk(arr: NDArray[np.uint8], center_rc: ArrayLike, radius_cells: float, value: int) -> None:
    """Max-composite a disk: cells whose centre is within ``radius_cells`` of ``center_rc``."""
    r, c = (float(v) for v in np.asarray(center_rc, dtype=np.float64).reshape(2))
    reach = radius_cells + 1e-9  # the box must hold every cell the tolerant test below admits
    r0, r1 = max(int(np.ceil(r - reach)), 0), min(int(np.floor(r + reach)) + 1, arr.shape[0])
    c0, c1 = max(int(np.ceil(c - reach)), 0), min(int(np.floor(c + reach)) + 1, arr.shape[1])
    if r1 <= r0 or c1 <= c0:
        return
    dr = (np.arange(r0, r1) - r)[:, None]
    dc = (np.arange(c0, c1) - c)[None, :]
    inside = dr * dr + dc * dc <= radius_cells * radius_cells + 1e-9
    view = arr[r0:r1, c0:c1]
    np.maximum(view, np.where(inside, np.uint8(value), np.uint8(0)), out=view)


def on_score_map(
    tfp_scores: ArrayLike,
    resolution_m: float,
    radius_m: float = DISK_RADIUS_M,
    values: Sequence[int] = ON_VALUES,
    min_separation_m: float = ON_MIN_SEPARATION_M,
) -> NDArray[np.uint8]:
    """The ON score map (SPEC §9): disks of ``values`` on the TFP map's top positions."""
    arr = np.asarray(tfp_scores)
    out = np.zeros(arr.shape, np.uint8)
    tops = top_positions(arr, len(values), min_separation_m, resolution_m)
    for rc, v in zip(tops, values, strict=False):  # fewer tops than values when the map has fewer peaks
        draw_disk(out, rc, radius_m / resolution_m, int(v))
    return out
