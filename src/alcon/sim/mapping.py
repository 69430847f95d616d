"""The internal map the robot builds from scratch during an episode (SPEC §3, mapping).

Every observation writes the true value of each visible cell. There is no pose noise here: the
ALC error lives in the prior map. Ground-truth unknown cells (outside the building, or never seen
by the SLAM run that made a real map) are opaque and are written as occupied [ours], since the
robot can neither see nor drive through them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alcon.world.grid import OCCUPIED, UNKNOWN, Grid, KnownBox


class InternalMap:
    """A trinary grid the same shape and frame as the ground truth, initially unknown."""

    def __init__(self, truth: Grid):
        observed_value = truth.cells.copy()
        observed_value[observed_value == UNKNOWN] = OCCUPIED
        self._observed_value = observed_value
        self.grid = Grid(np.full(truth.shape, UNKNOWN, dtype=np.uint8), truth.frame)
        self._known_box = KnownBox(truth.shape)

    def integrate(self, cells: NDArray[np.int64]) -> NDArray[np.int64]:
        """Write the visible ``cells``; return those that were unknown before."""
        if len(cells) == 0:
            return cells
        rows, cols = cells[:, 0], cells[:, 1]
        new = self.grid.cells[rows, cols] == UNKNOWN
        self.grid.cells[rows, cols] = self._observed_value[rows, cols]
        self._known_box.add(rows, cols)
        fresh: NDArray[np.int64] = cells[new]
        return fresh

    def known_window(self, margin: int = 2) -> tuple[slice, slice]:
        """Row and column slices of the known area's bounding box plus ``margin`` cells."""
        return self._known_box.window(margin)

    @property
    def known(self) -> NDArray[np.bool_]:
        known: NDArray[np.bool_] = self.grid.cells != UNKNOWN
        return known
