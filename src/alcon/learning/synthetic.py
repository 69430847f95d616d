"""Synthetic training data of the subgoal regressors (SPEC §9–§10, paper §DA/AR), numpy only.

One *sample* is a score map on a workspace's grid (0.1 m cells, grid index order), the mapped mask
the crop is taken from, and the ground-truth cell; :func:`make_dataset` turns samples into network
inputs through :mod:`alcon.learning.crop`, the same code inference uses.

- **ON [paper].** Three disks of radius r′ = 2 m with values 255, 150, 50, centred on distinct free
  cells, composited by maximum (so the 255 disk is never covered); the ground truth is the centroid of
  the 255 disk, i.e. its centre cell. **[ours]** Centres are at least ``min_sep_m`` = 1 m apart:
  close, overlapping disks are kept on purpose (a TFP top-3 often sits on one blob), only exact
  coincidences are excluded.
- **ALC [paper].** K ~ U(k_range); an RPG is drawn uniformly in the circle of radius K around a
  random free cell (**[ours]** the circle's centre plays the predicted PVP), one 255 disk of radius
  2 m is centred on the RPG, and the ground truth is the RPG (a continuous point, not snapped to a
  cell). The RPG may fall on a wall or outside the free space, as a drifted prior's PVP can.
- **Mapped region [ours].** The model's crop is the box of the mapped region (and of the scores,
  see :func:`alcon.learning.crop.input_crop`). To cover what a planner sees mid-episode, half the
  samples take the whole free space as mapped, half a random sub-rectangle of it (35–100 % of each
  side) — a partially explored internal map. Workspaces larger than ``max_extent_m`` (30 m; building
  floors) are cut to a random window of that size around a free cell first. One crop in five is then
  enlarged to a random side of up to 80 m around the original box, as when the internal map of a
  large floor reaches further: the models see crops of about 10–80 m (0.04–0.33 m per pixel).
- **Disks.** Drawn by :func:`alcon.semantics.score_map.draw_disk`, the function the planners draw
  their score maps with: a cell whose centre lies on the rim is inside in training as at inference.
- **Margins [paper].** Every mask is padded with non-free cells so that no disk is clipped by the
  grid border (the paper pre-expands the map by 3 m for the same reason).
- **Augmentation [paper DA, details ours].** Disk jitter (radius × U(0.9, 1.1), value ± 20, order
  kept), translation of the score content against the map (± 1 m per axis), speckle noise
  (Gaussian, σ = 8, on the mapped region, half the maps), dropped pixels (up to 2 % of disk pixels
  set to 0), and random flips / 90° rotations of map, mask and target together. The training loop
  adds the eight flips/rotations again, on the fly, in crop space.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from alcon.learning.crop import CropTransform, input_crop
from alcon.semantics.score_map import DISK_RADIUS_M, ON_VALUES, draw_disk

TRAIN_SEED_BASE: int = 1_000_000
"""Procedural training homes use seeds from here on, apart from the benchmark's small seeds."""

Kind = Literal["on", "alc"]


@dataclass(frozen=True)
class Augment:
    """Augmentation settings; :meth:`none` turns everything off."""

    flip: bool = True
    """Random flip of each axis."""
    rot90: bool = True
    """Random multiple of 90° rotation."""
    translate_m: float = 1.0
    """Largest shift of the score content against the map, per axis (m)."""
    radius_jitter: float = 0.1
    """Disk radius is r′ × U(1 − j, 1 + j)."""
    value_jitter: int = 20
    """Disk values move by up to ± this (the top disk only downwards), keeping their order."""
    noise_prob: float = 0.5
    """Probability that a map gets speckle noise."""
    noise_sigma: float = 8.0
    """Standard deviation of the speckle, in score units, on mapped cells."""
    drop_frac: float = 0.02
    """Largest fraction of disk pixels set to 0."""
    partial_map_prob: float = 0.5
    """Probability that the mapped region is a sub-rectangle rather than the whole free space."""
    max_extent_m: float = 30.0
    """Workspaces wider than this are cut to a random window of this size."""
    widen_prob: float = 0.2
    """Probability that the crop is enlarged as if the mapped region reached further."""
    widen_max_m: float = 80.0
    """Largest side (m) of an enlarged crop."""

    @classmethod
    def none(cls) -> Augment:
        return cls(False, False, 0.0, 0.0, 0, 0.0, 0.0, 0.0, 0.0, 1e9, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class Sample:
    """One synthetic map before cropping."""

    score_map: NDArray[np.uint8]
    """(rows, cols) scores 0..255."""
    mapped_mask: NDArray[np.bool_]
    """(rows, cols) mapped region."""
    target_cell: NDArray[np.float64]
    """Ground truth (row, col), float cell coordinates."""


# --------------------------------------------------------------------------- score maps


def _free_cells(free_mask: NDArray[np.bool_]) -> NDArray[np.intp]:
    idx = np.flatnonzero(free_mask)
    if idx.size == 0:
        raise ValueError("free mask has no free cell")
    return idx


def _jittered(rng: np.random.Generator, radius_m: float, jitter: float, resolution_m: float) -> float:
    scale = rng.uniform(1.0 - jitter, 1.0 + jitter) if jitter > 0 else 1.0
    return radius_m * scale / resolution_m


def on_score_map(
    free_mask: NDArray[np.bool_],
    rng: np.random.Generator,
    *,
    radius_m: float = DISK_RADIUS_M,
    values: tuple[int, ...] = ON_VALUES,
    min_sep_m: float = 1.0,
    resolution_m: float = 0.1,
    radius_jitter: float = 0.0,
    value_jitter: int = 0,
    _free_idx: NDArray[np.intp] | None = None,
) -> tuple[NDArray[np.uint8], NDArray[np.float64]]:
    """An ON score map and its ground truth, the centre cell ``(row, col)`` of the top disk."""
    free = np.asarray(free_mask, dtype=bool)
    idx = _free_cells(free) if _free_idx is None else _free_idx
    width = free.shape[1]
    min_sep2 = (min_sep_m / resolution_m) ** 2
    centres: list[NDArray[np.float64]] = []
    for _ in range(64):  # rejection sampling of well-separated centres; relaxed if the space is tiny
        cell = idx[rng.integers(idx.size)]
        rc = np.array([cell // width, cell % width], dtype=float)
        if all(float(np.sum((rc - p) ** 2)) >= min_sep2 for p in centres):
            centres.append(rc)
            if len(centres) == len(values):
                break
    while len(centres) < len(values):
        cell = idx[rng.integers(idx.size)]
        centres.append(np.array([cell // width, cell % width], dtype=float))
    vals = _jitter_values(values, value_jitter, rng)
    score = np.zeros(free.shape, np.uint8)
    for rc, v in zip(centres, vals, strict=True):
        draw_disk(score, rc, _jittered(rng, radius_m, radius_jitter, resolution_m), v)
    return score, centres[0]


def _jitter_values(values: Sequence[int], jitter: int, rng: np.random.Generator) -> list[int]:
    if jitter <= 0:
        return [int(v) for v in values]
    out = []
    for i, v in enumerate(values):
        lo = -jitter
        hi = 0 if i == 0 else jitter
        out.append(int(np.clip(v + rng.integers(lo, hi + 1), 1, 255)))
    # keep the order strict: the top disk must stay the top disk
    for i in range(1, len(out)):
        out[i] = min(out[i], out[i - 1] - 1)
    return out


def alc_score_map(
    free_mask: NDArray[np.bool_],
    rng: np.random.Generator,
    k_range_m: tuple[float, float] = (0.5, 6.0),
    *,
    radius_m: float = DISK_RADIUS_M,
    value: int = 255,
    resolution_m: float = 0.1,
    radius_jitter: float = 0.0,
    value_jitter: int = 0,
    _free_idx: NDArray[np.intp] | None = None,
) -> tuple[NDArray[np.uint8], NDArray[np.float64]]:
    """An ALC score map and its ground truth, the RPG ``(row, col)`` (float cells).

    K ~ U(k_range_m); the RPG is uniform in the circle of radius K around a random free cell; the
    disk is centred on the RPG.
    """
    free = np.asarray(free_mask, dtype=bool)
    idx = _free_cells(free) if _free_idx is None else _free_idx
    width = free.shape[1]
    cell = idx[rng.integers(idx.size)]
    k_cells = rng.uniform(k_range_m[0], k_range_m[1]) / resolution_m
    rho = k_cells * np.sqrt(rng.uniform())
    theta = rng.uniform(0.0, 2.0 * np.pi)
    rpg = np.array([cell // width + rho * np.sin(theta), cell % width + rho * np.cos(theta)])
    score = np.zeros(free.shape, np.uint8)
    v = _jitter_values([value], value_jitter, rng)[0]
    draw_disk(score, rpg, _jittered(rng, radius_m, radius_jitter, resolution_m), v)
    return score, rpg


# --------------------------------------------------------------------------- augmentation


def augment(
    score_map: NDArray[np.uint8],
    mapped_mask: NDArray[np.bool_],
    target_cell: NDArray[np.float64],
    rng: np.random.Generator,
    aug: Augment = Augment(),
    resolution_m: float = 0.1,
) -> Sample:
    """Translation, noise, flips and rotations, applied to map, mask and target consistently.

    The disk jitter is done when drawing (:func:`on_score_map`, :func:`alc_score_map`).
    """
    score = np.array(score_map, dtype=np.uint8, copy=True)
    mask = np.asarray(mapped_mask, dtype=bool)
    target = np.array(target_cell, dtype=float, copy=True)
    shift = int(round(aug.translate_m / resolution_m))
    if shift > 0:
        dr, dc = (int(v) for v in rng.integers(-shift, shift + 1, size=2))
        score = _shift(score, dr, dc)
        target += (dr, dc)
    if aug.drop_frac > 0:
        disk = score > 0
        n = int(np.count_nonzero(disk))
        n_drop = int(rng.uniform(0.0, aug.drop_frac) * n)
        if n_drop:
            cells = np.flatnonzero(disk)[rng.choice(n, n_drop, replace=False)]
            score.flat[cells] = 0
    if aug.noise_prob > 0 and rng.uniform() < aug.noise_prob and aug.noise_sigma > 0:
        cells = np.flatnonzero(mask)
        noisy = score.flat[cells] + rng.normal(0.0, aug.noise_sigma, cells.size)
        score.flat[cells] = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
    if aug.flip:
        for axis in (0, 1):
            if rng.uniform() < 0.5:
                score = np.flip(score, axis)
                mask = np.flip(mask, axis)
                target[axis] = score.shape[axis] - 1 - target[axis]
    if aug.rot90:
        for _ in range(int(rng.integers(4))):
            width = score.shape[1]
            score = np.rot90(score)
            mask = np.rot90(mask)
            target = np.array([width - 1 - target[1], target[0]])
    return Sample(score, mask, target)


def _shift(arr: NDArray[np.uint8], dr: int, dc: int) -> NDArray[np.uint8]:
    """Move the content by ``(dr, dc)`` cells, filling with 0."""
    out = np.zeros_like(arr)
    h, w = arr.shape
    src_r = slice(max(-dr, 0), h - max(dr, 0))
    dst_r = slice(max(dr, 0), h - max(-dr, 0))
    src_c = slice(max(-dc, 0), w - max(dc, 0))
    dst_c = slice(max(dc, 0), w - max(-dc, 0))
    out[dst_r, dst_c] = arr[src_r, src_c]
    return out


# --------------------------------------------------------------------------- samples and data sets


@dataclass(frozen=True, eq=False)
class _Workspace:
    free: NDArray[np.bool_]
    free_idx: NDArray[np.intp]
    bbox: tuple[int, int, int, int]


def _prepare(free_mask: NDArray[np.bool_], margin: int) -> _Workspace:
    free = np.pad(np.asarray(free_mask, dtype=bool), margin, constant_values=False)
    idx = _free_cells(free)
    rows, cols = np.flatnonzero(free.any(axis=1)), np.flatnonzero(free.any(axis=0))
    return _Workspace(free, idx, (int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1])))


def _window(ws: _Workspace, extent: int, margin: int, rng: np.random.Generator) -> _Workspace:
    """A random window of at most ``extent`` cells around a free cell, padded by ``margin``."""
    r0, r1, c0, c1 = ws.bbox
    if r1 - r0 < extent and c1 - c0 < extent:
        return ws
    cell = ws.free_idx[rng.integers(ws.free_idx.size)]
    r, c = divmod(int(cell), ws.free.shape[1])
    top = int(np.clip(r - rng.integers(extent), r0, max(r1 - extent + 1, r0)))
    left = int(np.clip(c - rng.integers(extent), c0, max(c1 - extent + 1, c0)))
    sub = ws.free[top : top + extent, left : left + extent]
    return _prepare(sub, margin)


def _mapped(ws: _Workspace, rng: np.random.Generator, aug: Augment) -> NDArray[np.bool_]:
    if aug.partial_map_prob <= 0 or rng.uniform() >= aug.partial_map_prob:
        return ws.free
    r0, r1, c0, c1 = ws.bbox
    h, w = r1 - r0 + 1, c1 - c0 + 1
    sh = max(int(h * rng.uniform(0.35, 1.0)), 1)
    sw = max(int(w * rng.uniform(0.35, 1.0)), 1)
    top = r0 + int(rng.integers(h - sh + 1))
    left = c0 + int(rng.integers(w - sw + 1))
    mask = np.zeros_like(ws.free)
    mask[top : top + sh, left : left + sw] = ws.free[top : top + sh, left : left + sw]
    return mask if mask.any() else ws.free


def make_sample(
    kind: Kind,
    ws: _Workspace,
    rng: np.random.Generator,
    aug: Augment,
    k_range_m: tuple[float, float],
    resolution_m: float,
) -> Sample:
    """One augmented sample on a prepared workspace."""
    if kind == "on":
        score, target = on_score_map(
            ws.free,
            rng,
            resolution_m=resolution_m,
            radius_jitter=aug.radius_jitter,
            value_jitter=aug.value_jitter,
            _free_idx=ws.free_idx,
        )
    elif kind == "alc":
        score, target = alc_score_map(
            ws.free,
            rng,
            k_range_m,
            resolution_m=resolution_m,
            radius_jitter=aug.radius_jitter,
            value_jitter=aug.value_jitter,
            _free_idx=ws.free_idx,
        )
    else:
        raise ValueError(f"unknown model kind {kind!r} (want 'on' or 'alc')")
    return augment(score, _mapped(ws, rng, aug), target, rng, aug, resolution_m)


def make_dataset(
    free_masks: Sequence[NDArray[np.bool_]],
    n_maps: int,
    kind: Kind,
    rng: np.random.Generator,
    *,
    aug: Augment = Augment(),
    k_range_m: tuple[float, float] = (0.5, 6.0),
    resolution_m: float = 0.1,
) -> tuple[NDArray[np.float32], NDArray[np.float32], list[CropTransform]]:
    """``n_maps`` network inputs ``X`` (n, 1, 240, 240) in [0, 1], targets ``y`` (n, 2) in crop
    ``(u, v)`` coordinates, and the crop of each map (for metres: ``side_m``)."""
    if not free_masks:
        raise ValueError("make_dataset needs at least one free mask")
    reach_m = DISK_RADIUS_M * (1.0 + aug.radius_jitter) + aug.translate_m + (k_range_m[1] if kind == "alc" else 0.0)
    margin = int(np.ceil(reach_m / resolution_m)) + 2
    extent = int(round(aug.max_extent_m / resolution_m))
    spaces = [_prepare(m, margin) for m in free_masks]
    X = np.empty((n_maps, 1, 240, 240), np.float32)
    y = np.empty((n_maps, 2), np.float32)
    transforms: list[CropTransform] = []
    for i in range(n_maps):
        ws = _window(spaces[int(rng.integers(len(spaces)))], extent, margin, rng)
        s = make_sample(kind, ws, rng, aug, k_range_m, resolution_m)
        t = input_crop(s.score_map, s.mapped_mask, resolution_m)
        if aug.widen_prob > 0 and rng.uniform() < aug.widen_prob:
            t = _widen(t, rng, aug.widen_max_m / resolution_m)
        t.apply(s.score_map, out=X[i, 0])
        y[i] = t.cell_to_crop(s.target_cell)
        transforms.append(t)
    return X, y, transforms


def _widen(t: CropTransform, rng: np.random.Generator, max_side: float) -> CropTransform:
    """A larger square crop that still holds ``t``'s window (a wider mapped region)."""
    if max_side <= t.side:
        return t
    side = float(rng.uniform(t.side, max_side))
    row0 = t.row0 - float(rng.uniform(0.0, side - t.side))
    col0 = t.col0 - float(rng.uniform(0.0, side - t.side))
    return CropTransform(row0, col0, side, t.size, t.resolution_m)


# --------------------------------------------------------------------------- workspaces


def default_free_masks(
    seed: int = 0,
    n_procedural: int = 40,
    shared_dirs: Sequence[str | Path] | None = None,
    first: int = 0,
) -> list[NDArray[np.bool_]]:
    """Free masks of the training workspaces.

    ``n_procedural`` homes from :func:`alcon.world.generator.generate_home` with seeds
    ``TRAIN_SEED_BASE + 10_000 * seed + i``, ``i = first .. first + n_procedural - 1`` (disjoint from
    the benchmark's seeds; validation takes other ``i`` than training), then every map
    YAML found under ``shared_dirs`` (recursively) through :func:`alcon.world.loader.load_workspace`.
    """
    from alcon.world.generator import generate_home

    masks: list[NDArray[np.bool_]] = []
    for i in range(first, first + n_procedural):
        ws = generate_home(TRAIN_SEED_BASE + 10_000 * seed + i)
        masks.append(np.asarray(ws.grid.cells) == 0)
    if shared_dirs:
        from alcon.world.loader import load_workspace

        for folder in shared_dirs:
            for path in sorted(Path(folder).rglob("*.yaml")):
                masks.append(np.asarray(load_workspace(path).grid.cells) == 0)
    return masks
