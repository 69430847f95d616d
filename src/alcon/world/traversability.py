"""Where the robot's centre may be: clearance from obstacles (SPEC §2).

The robot is a disc of radius 0.18 m. A cell is traversable when it is free and the distance
from its centre to the centre of every blocking cell is at least the radius: the costmap_2d
"inscribed radius" convention used by the shared maps (data README §1.6). On the ground truth,
unknown cells block. On an internal map [ours] only known obstacles block: unknown space would
otherwise keep every frontier (a free cell touching unknown) out of reach.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from alcon.world.grid import FREE, OCCUPIED, Grid

ROBOT_RADIUS_M: float = 0.18

EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


def clearance_m(blocking: NDArray[np.bool_], resolution_m: float) -> NDArray[np.float64]:
    """Distance (m) from each cell centre to the nearest blocking cell centre."""
    if not blocking.any():
        return np.full(blocking.shape, np.inf)
    distance_cells: NDArray[np.float64] = ndimage.distance_transform_edt(~blocking)
    return distance_cells * resolution_m


def robot_footprint(radius_m: float, resolution_m: float) -> NDArray[np.bool_]:
    """Cell offsets closer than ``radius_m`` to the centre: a blocking cell there removes the centre."""
    reach = int(np.ceil(radius_m / resolution_m))
    dr, dc = np.mgrid[-reach : reach + 1, -reach : reach + 1]
    inside: NDArray[np.bool_] = np.hypot(dr, dc) * resolution_m < radius_m - 1e-9
    return inside


def dilate_square(mask: NDArray[np.bool_], half: int) -> NDArray[np.bool_]:
    """Dilation by a (2·half + 1)² square, one cell shift at a time along each axis."""
    out: NDArray[np.bool_] = mask.copy()
    for axis in (0, 1):
        for _ in range(half):
            grown = out.copy()
            if axis == 0:
                grown[1:] |= out[:-1]
                grown[:-1] |= out[1:]
            else:
                grown[:, 1:] |= out[:, :-1]
                grown[:, :-1] |= out[:, 1:]
            out = grown
    return out


def traversable_mask(
    grid: Grid, radius_m: float = ROBOT_RADIUS_M, unknown_blocks: bool = True
) -> NDArray[np.bool_]:
    """Free cells with at least ``radius_m`` clearance from blocking cells.

    ``unknown_blocks=True`` is the ground-truth rule; ``False`` is the optimistic internal-map rule.
    A dilation by the robot footprint gives exactly the cells with clearance < radius, and is
    several times faster than a distance transform on the per-decision hot path.
    """
    free: NDArray[np.bool_] = grid.cells == FREE
    blocking: NDArray[np.bool_] = ~free if unknown_blocks else grid.cells == OCCUPIED
    footprint = robot_footprint(radius_m, grid.resolution_m)
    rows, cols = np.nonzero(footprint)
    footprint = footprint[rows.min() : rows.max() + 1, cols.min() : cols.max() + 1]
    if footprint.all():  # a square (0.18 m at 0.1 m cells: 3 x 3): shifted ORs, ten times faster
        near = dilate_square(blocking, footprint.shape[0] // 2)
    else:
        near = np.asarray(ndimage.binary_dilation(blocking, structure=footprint), dtype=bool)
    return free & ~near


def main_component(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The largest 8-connected component of ``mask`` (all False when ``mask`` is empty)."""
    labels, n = ndimage.label(mask, structure=EIGHT_CONNECTED)
    if n == 0:
        return np.zeros_like(mask, dtype=bool)
    counts = np.bincount(labels.ravel())
    counts[0] = 0
    largest: NDArray[np.bool_] = labels == int(np.argmax(counts))
    return largest
