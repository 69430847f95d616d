"""The drifted prior map handed to the planner (SPEC §4.6).

The prior is the ground truth moved by the SLAM drift: a true world point ``x`` appears in the
prior at ``T(x) = R(theta) (x - pvp) + pvp + e``, so the true PVP appears at the predicted PVP
``pvp + e``. The planner gets the moved obstacle grid, the predicted PVP(s) and K, all in the
internal map's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from alcon.world.grid import UNKNOWN, Grid


@dataclass(frozen=True)
class Drift:
    """The rigid drift of one prior map."""

    pvp_xy: tuple[float, float]
    """True PVP (m); the rotation pivot."""
    offset_xy: tuple[float, float]
    """Translation e (m): predicted PVP minus true PVP."""
    rotation_rad: float
    """Rotation about the PVP."""

    def apply(self, world_xy: np.ndarray) -> np.ndarray:
        """Where true points ``(..., 2)`` appear in the prior map."""
        c, s = math.cos(self.rotation_rad), math.sin(self.rotation_rad)
        d = np.asarray(world_xy, dtype=float) - self.pvp_xy
        rotated = np.stack([c * d[..., 0] - s * d[..., 1], s * d[..., 0] + c * d[..., 1]], axis=-1)
        return rotated + np.asarray(self.pvp_xy) + np.asarray(self.offset_xy)


@dataclass(frozen=True, eq=False)
class Prior:
    """What the planner knows from the prior map."""

    truth: Grid
    """Ground truth the prior grid is derived from (planners must use ``grid``, not this)."""
    drift: Drift
    """Drift of the obstacle grid (that of the first candidate PVP)."""
    predictions_xy: tuple[tuple[float, float], ...]
    """Predicted PVP of each candidate (m)."""
    k_m: tuple[float, ...]
    """Uncertainty radius K of each candidate (m)."""

    @cached_property
    def grid(self) -> Grid:
        """The drifted obstacle grid, resampled into the internal map's frame (nearest cell)."""
        pvp = self.truth.world_to_float_cell(self.drift.pvp_xy)
        pred = self.truth.world_to_float_cell(np.asarray(self.drift.pvp_xy) + self.drift.offset_xy)
        c, s = math.cos(self.drift.rotation_rad), math.sin(self.drift.rotation_rad)
        # Inverse rotation in (row, col) = (y, x) order, mapping prior cells back to true cells.
        inverse = np.array([[c, -s], [s, c]])
        offset = pvp - inverse @ pred
        cells = ndimage.affine_transform(
            self.truth.cells, inverse, offset=offset, order=0, mode="constant", cval=UNKNOWN
        )
        return Grid(cells.astype(np.uint8), self.truth.frame)
