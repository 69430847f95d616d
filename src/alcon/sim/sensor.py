"""The robot's field of view: a 3.2 m, 40 degree sector with line of sight (SPEC §3, paper).

The robot stands at a cell centre. Every cell whose centre lies inside the sector is tested for
line of sight by sampling the segment from the robot to that centre every quarter cell: it is
visible when no *earlier* sample falls in an opaque cell. Opaque cells themselves are visible,
so walls and solid objects are seen but hide what lies behind them. The ray samples depend only
on the cell offset, so they are computed once per sensor and reused for every pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class FovConfig:
    """Sensor geometry."""

    range_m: float = 3.2
    """Sector radius (paper)."""
    fov_deg: float = 40.0
    """Sector opening angle (paper)."""
    samples_per_cell: int = 4
    """Line-of-sight samples per cell of ray length."""


def _changes(cells: NDArray[np.int16]) -> NDArray[np.bool_]:
    """Samples that differ from the previous one along each ray (repeats add nothing)."""
    out = np.ones(cells.shape[:2], dtype=bool)
    out[:, 1:] = (cells[:, 1:] != cells[:, :-1]).any(axis=-1)
    return out


def _compact(cells: NDArray[np.int16], keep: NDArray[np.bool_]) -> NDArray[np.int16]:
    """Per ray, the kept samples in order, padded with the robot's own cell (0, 0)."""
    width = max(int(keep.sum(axis=1).max()), 1)
    order = np.argsort(~keep, axis=1, kind="stable")[:, :width]
    out = np.take_along_axis(cells, order[..., None], axis=1)
    out[~np.take_along_axis(keep, order, axis=1)] = 0
    return out


class FovSensor:
    """Line-of-sight sector visibility on a fixed opacity grid."""

    def __init__(self, opaque: NDArray[np.bool_], resolution_m: float, config: FovConfig = FovConfig()):
        self.config = config
        self.resolution_m = resolution_m
        # Pad by the range so ray lookups never leave the array; outside the map is opaque.
        self._pad = int(math.ceil(config.range_m / resolution_m)) + 1
        self._opaque = np.pad(np.asarray(opaque, dtype=bool), self._pad, constant_values=True)
        reach = int(math.floor(config.range_m / resolution_m + 1e-9))
        dr, dc = np.mgrid[-reach : reach + 1, -reach : reach + 1]
        dist_m = np.hypot(dr, dc) * resolution_m
        keep = (dist_m <= config.range_m + 1e-9) & ((dr != 0) | (dc != 0))
        self._offsets: NDArray[np.int64] = np.stack([dr[keep], dc[keep]], axis=-1)
        self._angles = np.arctan2(dr[keep], dc[keep])  # rows are +y, cols are +x
        # Samples strictly between the robot and the cell: t in (0, 1), excluding the end cell.
        n_samples = config.samples_per_cell * (reach + 1)
        t = (np.arange(1, n_samples + 1) / (n_samples + 1))[None, :, None]
        points = self._offsets[:, None, :] * t
        sample_cells = np.floor(points + 0.5).astype(np.int16)
        # Where consecutive samples change row and column at once, the ray slips between two
        # corner-touching cells: it is blocked if both are opaque (a one-cell diagonal wall).
        prev = np.concatenate([np.zeros_like(sample_cells[:, :1]), sample_cells[:, :-1]], axis=1)
        diagonal = (prev != sample_cells).all(axis=-1)
        side_a = np.stack([prev[..., 0], sample_cells[..., 1]], axis=-1)
        side_b = np.stack([sample_cells[..., 0], prev[..., 1]], axis=-1)
        is_end = (sample_cells == self._offsets[:, None, :]).all(axis=-1)
        sample_cells[is_end] = 0  # the end cell itself may be opaque: it is what is seen
        self._samples = _compact(sample_cells, _changes(sample_cells))
        self._side_a = _compact(side_a, diagonal)
        self._side_b = _compact(side_b, diagonal)
        self._reach = reach
        self._offset_index = np.full((2 * reach + 1, 2 * reach + 1), -1, dtype=np.int64)
        self._offset_index[self._offsets[:, 0] + reach, self._offsets[:, 1] + reach] = np.arange(len(self._offsets))

    def line_of_sight(self, from_cells: NDArray[np.int64], to_cells: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether each ``to`` cell is seen from its ``from`` cell, ignoring heading (same rays as the FOV)."""
        d = np.asarray(to_cells, dtype=np.int64) - np.asarray(from_cells, dtype=np.int64)
        inside = (np.abs(d) <= self._reach).all(axis=1)
        idx = np.full(len(d), -1, dtype=np.int64)
        idx[inside] = self._offset_index[d[inside, 0] + self._reach, d[inside, 1] + self._reach]
        ok = idx >= 0
        out = np.zeros(len(d), dtype=bool)
        if ok.any():
            base = np.asarray(from_cells, dtype=np.int64)[ok] + self._pad
            out[ok] = ~self._blocked(idx[ok], base[:, None, 0], base[:, None, 1])
        return out

    def _blocked(self, idx: NDArray[np.int64], r0: int | NDArray[np.int64], c0: int | NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether the rays of offsets ``idx`` from padded cell(s) ``(r0, c0)`` hit an opaque cell."""
        def opaque(cells: NDArray[np.int16]) -> NDArray[np.bool_]:
            hit: NDArray[np.bool_] = self._opaque[cells[..., 0] + r0, cells[..., 1] + c0]
            return hit

        through = opaque(self._samples[idx]).any(axis=1)
        between = (opaque(self._side_a[idx]) & opaque(self._side_b[idx])).any(axis=1)
        blocked: NDArray[np.bool_] = np.logical_or(through, between)
        return blocked

    def visible_cells(self, cell: tuple[int, int], yaw_rad: float) -> NDArray[np.int64]:
        """``(n, 2)`` cells seen from the centre of ``cell`` facing ``yaw_rad`` (robot cell included)."""
        half = math.radians(self.config.fov_deg) / 2
        delta = np.abs((self._angles - yaw_rad + math.pi) % (2 * math.pi) - math.pi)
        in_sector = np.flatnonzero(delta <= half + 1e-9)
        r0, c0 = int(cell[0]) + self._pad, int(cell[1]) + self._pad
        blocked = self._blocked(in_sector, r0, c0)
        seen = self._offsets[in_sector[~blocked]] + (r0, c0)
        inside = ~self._opaque_outside(seen)
        seen = seen[inside] - self._pad
        return np.concatenate([np.array([[int(cell[0]), int(cell[1])]]), seen]).astype(np.int64)

    def _opaque_outside(self, padded_cells: NDArray[np.int64]) -> NDArray[np.bool_]:
        rows, cols = self._opaque.shape
        p = self._pad
        outside: NDArray[np.bool_] = (
            (padded_cells[:, 0] < p)
            | (padded_cells[:, 0] >= rows - p)
            | (padded_cells[:, 1] < p)
            | (padded_cells[:, 1] >= cols - p)
        )
        return outside
