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
        self._offsets = np.stack([dr[keep], dc[keep]], axis=-1)
        self._angles = np.arctan2(dr[keep], dc[keep])  # rows are +y, cols are +x
        # Samples strictly between the robot and the cell: t in (0, 1), excluding the end cell.
        n_samples = config.samples_per_cell * (reach + 1)
        t = (np.arange(1, n_samples + 1) / (n_samples + 1))[None, :, None]
        points = self._offsets[:, None, :] * t
        sample_cells = np.floor(points + 0.5).astype(np.int16)
        is_end = (sample_cells == self._offsets[:, None, :]).all(axis=-1)
        sample_cells[is_end] = 0  # the robot's own cell: never opaque for a placed robot
        self._samples = sample_cells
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
            samples = self._samples[idx[ok]]
            blocked = self._opaque[samples[..., 0] + base[:, None, 0], samples[..., 1] + base[:, None, 1]].any(axis=1)
            out[ok] = ~blocked
        return out

    def visible_cells(self, cell: tuple[int, int], yaw_rad: float) -> NDArray[np.int64]:
        """``(n, 2)`` cells seen from the centre of ``cell`` facing ``yaw_rad`` (robot cell included)."""
        half = math.radians(self.config.fov_deg) / 2
        delta = np.abs((self._angles - yaw_rad + math.pi) % (2 * math.pi) - math.pi)
        in_sector = np.flatnonzero(delta <= half + 1e-9)
        r0, c0 = int(cell[0]) + self._pad, int(cell[1]) + self._pad
        samples = self._samples[in_sector]
        blocked = self._opaque[samples[..., 0] + r0, samples[..., 1] + c0].any(axis=1)
        seen = self._offsets[in_sector[~blocked]] + (r0, c0)
        inside = ~self._opaque_outside(seen)
        seen = seen[inside] - self._pad
        return np.concatenate([np.array([[int(cell[0]), int(cell[1])]]), seen]).astype(np.int64)

    def _opaque_outside(self, padded_cells: NDArray[np.int64]) -> NDArray[np.bool_]:
        rows, cols = self._opaque.shape
        p = self._pad
        return (
            (padded_cells[:, 0] < p)
            | (padded_cells[:, 0] >= rows - p)
            | (padded_cells[:, 1] < p)
            | (padded_cells[:, 1] >= cols - p)
        )
