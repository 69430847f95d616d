"""The one input preprocessing of the learned subgoal regressors (SPEC §9), numpy only.

Training (:mod:`alcon.learning.synthetic`) and inference (:class:`alcon.learning.weights.SubgoalRegressor`)
both go through :func:`input_crop` and :meth:`CropTransform.apply`; nothing else resizes a score map
for a model.

The crop **[paper]**: the bounding box of the mapped region, padded by 3 m, resized to 240×240 with
scores scaled from [0, 255] to [0, 1].

Decisions **[ours]**:

- **Square crop.** The padded box is grown to a square about its centre (the longer side wins), so
  one crop pixel has the same metric size along both axes (``side_m / 240``). A non-square box
  stretched to 240×240 would make the network's notion of "a 2 m disk" depend on the map's aspect
  ratio, and the regression error in metres would differ per axis.
- **Scores widen the box.** :func:`input_crop` takes the box of ``mapped_mask | (score_map > 0)``:
  a score disk drawn partly or wholly outside the explored region (an ALC prior disk, §10) is never
  cut off. The paper pads by 3 m for the same reason (a disk reaching the border hurts regression).
- **Outside the grid is 0.** The square may reach past the source grid; those pixels read 0.
- **Area resampling.** Each crop pixel is the mean of the source over a box of
  ``max(side / 240, 1)`` cells centred on the pixel (exact and separable: a few weighted taps per
  pixel and axis, about 0.3 ms for a 43 m crop of a 480×480 map on one core). When
  downsampling this is an area average (no aliasing of thin features); when upsampling a box of one
  cell over piecewise-constant cells is exactly bilinear interpolation between cell centres.
- **Frames.** Crop pixel ``[i, j]`` keeps the grid's orientation (row ``i`` grows with y). Crop
  coordinates are ``(u, v)`` in [0, 1]², ``u`` along columns (x), ``v`` along rows (y); pixel
  ``[i, j]``'s centre is ``((j + 0.5) / 240, (i + 0.5) / 240)``. Cell coordinates are float
  ``(row, col)`` with integers at cell centres (as :meth:`alcon.world.grid.GridFrame.cell_to_world`).
  :meth:`CropTransform.cell_to_crop` and :meth:`CropTransform.crop_to_cell` are exact inverses
  (affine), valid outside [0, 1]² too: a model output outside the unit square maps to a cell outside
  the crop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

INPUT_SIZE: int = 240
"""Edge length in pixels of the network input [paper]."""
PAD_M: float = 3.0
"""Padding of the mapped region's bounding box in metres [paper]."""


@dataclass(frozen=True)
class CropTransform:
    """A square window of a grid, resampled to ``size``×``size`` pixels.

    The window is given in *edge* coordinates (cell ``(r, c)`` covers ``[r, r+1) × [c, c+1)``).
    """

    row0: float
    """Edge coordinate (cells) of the window's lower row boundary (minimum y)."""
    col0: float
    """Edge coordinate (cells) of the window's lower column boundary (minimum x)."""
    side: float
    """Window edge length in cells (> 0)."""
    size: int = INPUT_SIZE
    """Output edge length in pixels."""
    resolution_m: float = 0.1
    """Cell size of the source grid in metres."""

    @property
    def side_m(self) -> float:
        """Window edge length in metres."""
        return self.side * self.resolution_m

    @property
    def metres_per_pixel(self) -> float:
        """Metric size of one crop pixel."""
        return self.side_m / self.size

    def cell_to_crop(self, cell_rc: ArrayLike) -> NDArray[np.float64]:
        """Float cell ``(row, col)`` (``(..., 2)``) to crop ``(u, v)`` (``(..., 2)``)."""
        rc = np.asarray(cell_rc, dtype=float)
        u = (rc[..., 1] + 0.5 - self.col0) / self.side
        v = (rc[..., 0] + 0.5 - self.row0) / self.side
        return np.stack([u, v], axis=-1)

    def crop_to_cell(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Crop ``(u, v)`` (``(..., 2)``) to float cell ``(row, col)``; inverse of :meth:`cell_to_crop`."""
        p = np.asarray(uv, dtype=float)
        row = p[..., 1] * self.side + self.row0 - 0.5
        col = p[..., 0] * self.side + self.col0 - 0.5
        return np.stack([row, col], axis=-1)

    def apply(self, score_map: ArrayLike, out: NDArray[np.float32] | None = None) -> NDArray[np.float32]:
        """Resample a score map (values 0..255, any numeric dtype) to ``(size, size)`` float32 in [0, 1].

        ``out``, if given, is a float32 ``(size, size)`` array written in place and returned.
        """
        src = np.asarray(score_map)
        if src.ndim != 2 or src.size == 0:
            raise ValueError(f"score map must be a non-empty 2-D array, got shape {src.shape}")
        k_r, w_r = _taps(self.row0, self.side, self.size, src.shape[0])
        k_c, w_c = _taps(self.col0, self.side, self.size, src.shape[1])
        c_lo = int(k_c[0, 0])
        c_hi = int(k_c[-1, -1]) + 1
        # rows: gather the taps of every output row (only the columns the crop uses), weighted sum
        rows = np.einsum("it,itc->ic", w_r, src[k_r, c_lo:c_hi].astype(np.float32, copy=False))
        # columns: the same along axis 1, with the 1/255 scaling folded into the weights
        res = np.einsum("jt,ijt->ij", w_c * np.float32(1.0 / 255.0), rows[:, k_c - c_lo])
        if out is None:
            out = np.empty((self.size, self.size), np.float32)
        np.clip(res, 0.0, 1.0, out=out)  # weights sum to 1 up to rounding
        return out


def _taps(edge0: float, side: float, size: int, n: int) -> tuple[NDArray[np.intp], NDArray[np.float32]]:
    """Source cells and weights of each output pixel along one axis.

    Output pixel ``i`` averages the source over the box of width ``w = max(side / size, 1)`` cells
    centred on its centre; cell ``k``'s weight is its overlap with the box divided by ``w``. Cells
    outside ``[0, n)`` count as 0. Returns ``(size, T)`` indices (clipped into the grid, their weight
    is then 0) and float32 weights, ``T = ceil(w) + 1`` taps.
    """
    w = max(side / size, 1.0)
    centres = edge0 + (np.arange(size, dtype=np.float64) + 0.5) * (side / size)
    lo = np.clip(centres - w / 2, 0.0, float(n))
    hi = np.clip(centres + w / 2, 0.0, float(n))
    n_taps = int(np.ceil(w)) + 1
    k = np.floor(lo).astype(np.intp)[:, None] + np.arange(n_taps)
    weight = np.minimum(hi[:, None], k + 1) - np.maximum(lo[:, None], k)
    np.clip(weight, 0.0, None, out=weight)
    np.clip(k, 0, n - 1, out=k)
    return k, (weight / w).astype(np.float32)


def crop_box(
    mapped_mask: ArrayLike,
    pad_m: float = PAD_M,
    resolution_m: float = 0.1,
    size: int = INPUT_SIZE,
) -> CropTransform:
    """The square crop around the bounding box of ``mapped_mask`` padded by ``pad_m``.

    An empty mask (nothing mapped yet) falls back to the whole grid, padded likewise.
    """
    mask = np.asarray(mapped_mask, dtype=bool)
    if mask.ndim != 2:
        raise ValueError(f"mapped mask must be 2-D, got shape {mask.shape}")
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        r_min, r_max, c_min, c_max = 0, mask.shape[0] - 1, 0, mask.shape[1] - 1
    else:
        r_min, r_max, c_min, c_max = int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1])
    return _square(r_min, r_max, c_min, c_max, pad_m, resolution_m, size)


def _square(
    r_min: int, r_max: int, c_min: int, c_max: int, pad_m: float, resolution_m: float, size: int
) -> CropTransform:
    pad = pad_m / resolution_m
    height = r_max + 1 - r_min + 2 * pad
    width = c_max + 1 - c_min + 2 * pad
    side = float(max(height, width))
    row_mid = (r_min + r_max + 1) / 2.0
    col_mid = (c_min + c_max + 1) / 2.0
    return CropTransform(row_mid - side / 2.0, col_mid - side / 2.0, side, size, float(resolution_m))


def input_crop(
    score_map: ArrayLike,
    mapped_mask: ArrayLike,
    resolution_m: float = 0.1,
    pad_m: float = PAD_M,
    size: int = INPUT_SIZE,
) -> CropTransform:
    """The crop a model sees: :func:`crop_box` of ``mapped_mask | (score_map > 0)``.

    Both arrays have the same shape (grid index order).
    """
    scores = np.asarray(score_map)
    mask = np.asarray(mapped_mask, dtype=bool)
    if scores.shape != mask.shape:
        raise ValueError(f"score map {scores.shape} and mapped mask {mask.shape} differ in shape")
    # bounding boxes of the two masks separately: avoids building the union array
    boxes = [b for b in (_bbox(mask), _bbox(scores > 0)) if b is not None]
    if not boxes:
        return crop_box(mask, pad_m, resolution_m, size)
    r_min = min(b[0] for b in boxes)
    r_max = max(b[1] for b in boxes)
    c_min = min(b[2] for b in boxes)
    c_max = max(b[3] for b in boxes)
    return _square(r_min, r_max, c_min, c_max, pad_m, resolution_m, size)


def _bbox(mask: NDArray[np.bool_]) -> tuple[int, int, int, int] | None:
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1])


def preprocess(
    score_map: ArrayLike,
    mapped_mask: ArrayLike,
    resolution_m: float = 0.1,
    out: NDArray[np.float32] | None = None,
) -> tuple[NDArray[np.float32], CropTransform]:
    """:func:`input_crop` then :meth:`CropTransform.apply`: the model input and its transform."""
    t = input_crop(score_map, mapped_mask, resolution_m)
    return t.apply(score_map, out=out), t
