"""Maps of any cell size on the planning grid (SPEC §2, §14; paper: 0.1 m cells).

A map with cells of 0.02–0.2 m is resampled to the planning grid (``planning_resolution_m``, 0.1 m
by default) *conservatively*: a planning cell is OCCUPIED if any map cell it overlaps is, FREE if
it overlaps free cells and no occupied one, UNKNOWN otherwise. The overlap is by area: a map cell
that shares only an edge with a planning cell is not in it. Planning cells outside the map are
UNKNOWN. The planning grid lies on a *lattice*: its cell edges are a whole number of planning
cells from an anchor point (by default the map's own origin), so that growing maps keep their
planning cells in place. Where the two frames are the same, resampling is a copy.

Cell indices of the two grids are never mixed: conversions go through world metres
(:meth:`GridFrame.cell_to_world` / :meth:`GridFrame.world_to_cell`) or through the source ranges
of this module.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from alcon.world.grid import FREE, OCCUPIED, RESOLUTION_M, UNKNOWN, Grid, GridFrame

PLANNING_RESOLUTION_M: float = RESOLUTION_M
"""Cell size of the planning grid: the paper's 0.1 m."""

_EDGE_TOLERANCE: float = 1e-6
"""Fraction of a source cell below which an overlap is a shared edge (floating-point noise)."""


def same_frame(a: GridFrame, b: GridFrame) -> bool:
    """Whether two frames describe the same cells (origin and resolution within 1e-9 of a cell)."""
    tol = 1e-9 * min(a.resolution_m, b.resolution_m)
    return (
        a.shape == b.shape
        and abs(a.resolution_m - b.resolution_m) <= tol
        and abs(a.origin_xy[0] - b.origin_xy[0]) <= tol
        and abs(a.origin_xy[1] - b.origin_xy[1]) <= tol
    )


def lattice_frame(
    lo_xy: tuple[float, float], hi_xy: tuple[float, float], resolution_m: float, anchor_xy: tuple[float, float]
) -> GridFrame:
    """The smallest grid of ``resolution_m`` cells whose edges lie on the lattice through ``anchor_xy``
    and which covers the box from ``lo_xy`` to ``hi_xy`` (m)."""
    tol = _EDGE_TOLERANCE
    lo_c = [math.floor((lo_xy[k] - anchor_xy[k]) / resolution_m + tol) for k in (0, 1)]
    hi_c = [math.ceil((hi_xy[k] - anchor_xy[k]) / resolution_m - tol) for k in (0, 1)]
    shape = (max(hi_c[1] - lo_c[1], 1), max(hi_c[0] - lo_c[0], 1))
    origin = (anchor_xy[0] + lo_c[0] * resolution_m, anchor_xy[1] + lo_c[1] * resolution_m)
    return GridFrame(shape, float(resolution_m), origin)


def extent_xy(frame: GridFrame) -> tuple[tuple[float, float], tuple[float, float]]:
    """Lower-left and upper-right corners (m) of a grid."""
    w, h = frame.size_m
    ox, oy = frame.origin_xy
    return (ox, oy), (ox + w, oy + h)


def planning_frame(frame: GridFrame, resolution_m: float = PLANNING_RESOLUTION_M) -> GridFrame:
    """The planning grid of a map: ``resolution_m`` cells from the map's origin, covering the map."""
    lo, hi = extent_xy(frame)
    return lattice_frame(lo, hi, resolution_m, frame.origin_xy)


def source_ranges(dst: GridFrame, src: GridFrame, axis: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """For each row (``axis`` 0) or column (1) of ``dst``, the half-open range ``[lo, hi)`` of the
    rows or columns of ``src`` it overlaps by a positive length, clipped to ``src``."""
    k = 1 - axis  # rows run along y (origin index 1), columns along x (index 0)
    n_dst, n_src = dst.shape[axis], src.shape[axis]
    edges = dst.origin_xy[k] + np.arange(n_dst + 1) * dst.resolution_m
    pos = (edges - src.origin_xy[k]) / src.resolution_m
    lo = np.clip(np.floor(pos[:-1] + _EDGE_TOLERANCE), 0, n_src).astype(np.int64)
    hi = np.clip(np.ceil(pos[1:] - _EDGE_TOLERANCE), 0, n_src).astype(np.int64)
    return lo, np.maximum(hi, lo)


def _integer_factor(dst: GridFrame, src: GridFrame) -> tuple[int, int, int] | None:
    """``(f, row0, col0)`` when each ``dst`` cell is exactly an ``f`` x ``f`` block of ``src``
    cells and ``dst`` cell (0, 0) starts at ``src`` cell ``(row0, col0)``; else None."""
    ratio = dst.resolution_m / src.resolution_m
    f = int(round(ratio))
    if f < 1 or abs(ratio - f) > _EDGE_TOLERANCE:
        return None
    start = []
    for k in (1, 0):
        s = (dst.origin_xy[k] - src.origin_xy[k]) / src.resolution_m
        if abs(s - round(s)) > _EDGE_TOLERANCE * f:
            return None
        start.append(int(round(s)))
    return f, start[0], start[1]


def _block_any(mask: NDArray[np.bool_], f: int, row0: int, col0: int, shape: tuple[int, int]) -> NDArray[np.bool_]:
    """Whether each ``f`` x ``f`` block of ``mask`` starting at ``(row0, col0)`` holds a True;
    blocks reaching outside ``mask`` read False there. (An OR of ``f`` strided row slices, then of
    ``f`` column slices: several times faster than ``any`` over a 4-D reshape.)"""
    rows, cols = shape
    if row0 >= 0 and col0 >= 0 and row0 + rows * f <= mask.shape[0] and col0 + cols * f <= mask.shape[1]:
        src = mask[row0 : row0 + rows * f, col0 : col0 + cols * f]
    else:
        src = np.zeros((rows * f, cols * f), dtype=bool)
        r_lo, c_lo = max(row0, 0), max(col0, 0)
        r_hi, c_hi = min(row0 + rows * f, mask.shape[0]), min(col0 + cols * f, mask.shape[1])
        if r_hi > r_lo and c_hi > c_lo:
            src[r_lo - row0 : r_hi - row0, c_lo - col0 : c_hi - col0] = mask[r_lo:r_hi, c_lo:c_hi]
    by_rows = src[0::f].copy()
    for k in range(1, f):
        by_rows |= src[k::f]
    out: NDArray[np.bool_] = by_rows[:, 0::f].copy()
    for k in range(1, f):
        out |= by_rows[:, k::f]
    return out


def _range_any(mask: NDArray[np.bool_], rows: tuple[NDArray[np.int64], NDArray[np.int64]],
               cols: tuple[NDArray[np.int64], NDArray[np.int64]]) -> NDArray[np.bool_]:
    """Whether each rectangle ``rows[i] x cols[j]`` of ``mask`` holds a True (summed-area table)."""
    table = np.zeros((mask.shape[0] + 1, mask.shape[1] + 1), dtype=np.int64)
    np.cumsum(np.cumsum(mask, axis=0, dtype=np.int64), axis=1, out=table[1:, 1:])
    (r0, r1), (c0, c1) = rows, cols
    count = table[np.ix_(r1, c1)] - table[np.ix_(r0, c1)] - table[np.ix_(r1, c0)] + table[np.ix_(r0, c0)]
    out: NDArray[np.bool_] = count > 0
    return out


def resample_cells(cells: NDArray[np.uint8], src: GridFrame, dst: GridFrame) -> NDArray[np.uint8]:
    """Trinary ``cells`` of grid ``src`` resampled conservatively onto grid ``dst`` (module doc)."""
    if cells.shape != src.shape:
        raise ValueError(f"cells of shape {cells.shape} do not match the frame's {src.shape}")
    if same_frame(src, dst):
        copy: NDArray[np.uint8] = np.array(cells, dtype=np.uint8, copy=True)
        return copy
    return resample_masks(cells == OCCUPIED, cells == FREE, src, dst)


def resample_masks(occupied: NDArray[np.bool_], free: NDArray[np.bool_], src: GridFrame, dst: GridFrame) -> NDArray[np.uint8]:
    """:func:`resample_cells` of a grid given as its occupied and free masks (the rest unknown)."""
    if occupied.shape != src.shape or free.shape != src.shape:
        raise ValueError(f"masks of shape {occupied.shape}, {free.shape} do not match the frame's {src.shape}")
    block = _integer_factor(dst, src)
    if block is not None:
        f, row0, col0 = block
        any_occupied = _block_any(occupied, f, row0, col0, dst.shape)
        any_free = _block_any(free, f, row0, col0, dst.shape)
    else:
        rows, cols = source_ranges(dst, src, 0), source_ranges(dst, src, 1)
        any_occupied = _range_any(occupied, rows, cols)
        any_free = _range_any(free, rows, cols)
    out = np.full(dst.shape, UNKNOWN, dtype=np.uint8)
    out[any_free] = FREE
    out[any_occupied] = OCCUPIED
    return out


def resample_grid(grid: Grid, resolution_m: float = PLANNING_RESOLUTION_M) -> Grid:
    """``grid`` on its planning grid (:func:`planning_frame`); the grid itself when nothing changes."""
    dst = planning_frame(grid.frame, resolution_m)
    if same_frame(grid.frame, dst):
        return grid
    return Grid(resample_cells(grid.cells, grid.frame, dst), dst)


def sample_nearest(values: NDArray[np.int32], src: GridFrame, dst: GridFrame, fill: int = 0) -> NDArray[np.int32]:
    """Per ``dst`` cell, the value of the ``src`` cell holding its centre (``fill`` outside ``src``):
    labels such as room ids, which cannot be mixed."""
    if same_frame(src, dst):
        copy: NDArray[np.int32] = np.array(values, dtype=np.int32, copy=True)
        return copy
    rows = np.arange(dst.shape[0])
    cols = np.arange(dst.shape[1])
    ys = dst.cell_to_world(np.stack([rows, np.zeros_like(rows)], axis=-1))[:, 1]
    xs = dst.cell_to_world(np.stack([np.zeros_like(cols), cols], axis=-1))[:, 0]
    r = np.floor((ys - src.origin_xy[1]) / src.resolution_m).astype(np.int64)
    c = np.floor((xs - src.origin_xy[0]) / src.resolution_m).astype(np.int64)
    out = np.full(dst.shape, fill, dtype=np.int32)
    ok_r, ok_c = (r >= 0) & (r < src.shape[0]), (c >= 0) & (c < src.shape[1])
    out[np.ix_(ok_r, ok_c)] = values[np.ix_(r[ok_r], c[ok_c])]
    return out


def covering_cells(
    inner: GridFrame, outer: GridFrame, rows: tuple[int, int], cols: tuple[int, int]
) -> tuple[tuple[int, int], tuple[int, int]]:
    """The ``outer`` rows and columns (half-open, clipped) that overlap the block ``rows`` x ``cols``
    (half-open) of ``inner``: where a change of those ``inner`` cells shows on ``outer``."""
    out = []
    for axis, (lo, hi) in ((0, rows), (1, cols)):
        k = 1 - axis
        a = (inner.origin_xy[k] + lo * inner.resolution_m - outer.origin_xy[k]) / outer.resolution_m
        b = (inner.origin_xy[k] + hi * inner.resolution_m - outer.origin_xy[k]) / outer.resolution_m
        n = outer.shape[axis]
        out.append((min(max(math.floor(a + _EDGE_TOLERANCE), 0), n), min(max(math.ceil(b - _EDGE_TOLERANCE), 0), n)))
    return (out[0][0], max(out[0][1], out[0][0])), (out[1][0], max(out[1][1], out[1][0]))


def sub_frame(frame: GridFrame, rows: tuple[int, int], cols: tuple[int, int]) -> GridFrame:
    """The frame of the block ``rows`` x ``cols`` (half-open) of ``frame``."""
    ox, oy = frame.origin_xy
    res = frame.resolution_m
    return GridFrame((rows[1] - rows[0], cols[1] - cols[0]), res, (ox + cols[0] * res, oy + rows[0] * res))
