"""Frontier extraction and clustering (SPEC §6, after explore_lite).

A frontier cell is a known-free cell of the internal map with an unknown 4-neighbour. Frontier
cells are grouped by 8-connectivity; clusters shorter than ``min_frontier_size_m`` (0.5 m,
explore_lite's ``min_frontier_size``) are dropped, and so are clusters with no traversable,
reachable cell. [ours] The size counts every frontier cell, as explore_lite does, not only the
traversable ones: a 0.7 m door has just 3-5 cells with 0.18 m clearance, and the SPEC's literal
rule would drop the frontier in nearly every doorway. The subgoal is always traversable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from alcon.world.grid import FREE, UNKNOWN

MIN_FRONTIER_SIZE_M: float = 0.5


@dataclass(frozen=True, eq=False)
class FrontierCluster:
    """One 8-connected group of frontier cells (cells in the caller's index frame)."""

    cells: NDArray[np.int64]
    """``(n, 2)`` frontier cells."""
    centroid: NDArray[np.float64]
    """Mean ``(row, col)`` of the cells."""
    size_m: float
    """Cell count times the resolution: the frontier's length."""
    goal: NDArray[np.int64]
    """The reachable traversable cell of the cluster nearest its centroid (the subgoal)."""
    distance_m: float
    """Geodesic distance from the robot to ``goal``."""


def frontier_mask(cells: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Known-free cells with an unknown 4-neighbour."""
    unknown = np.equal(cells, UNKNOWN)
    touches = np.zeros_like(unknown)
    touches[1:, :] |= unknown[:-1, :]
    touches[:-1, :] |= unknown[1:, :]
    touches[:, 1:] |= unknown[:, :-1]
    touches[:, :-1] |= unknown[:, 1:]
    return np.equal(cells, FREE) & touches


@njit(cache=True, nogil=True)
def _groups(frontier: NDArray[np.bool_], cols: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:  # pragma: no cover - compiled
    """8-connected groups of a flat mask with ``cols`` columns (cleared as it goes): the flat
    indices group by group, each group in raster order and the groups in the order of their first
    cell (as ``scipy.ndimage.label`` numbers them), and where each group starts, then the total."""
    size = frontier.shape[0]
    rows = size // cols
    members = np.empty(np.count_nonzero(frontier), np.int64)
    starts = [0]
    n = 0
    for seed in range(size):
        if not frontier[seed]:
            continue
        frontier[seed] = False  # a cell is cleared when it joins a group
        first = n
        members[n] = seed
        n += 1
        head = first
        while head < n:
            v = members[head]
            head += 1
            r, c = v // cols, v % cols
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    rr, cc = r + dr, c + dc
                    if 0 <= rr < rows and 0 <= cc < cols and frontier[rr * cols + cc]:
                        frontier[rr * cols + cc] = False
                        members[n] = rr * cols + cc
                        n += 1
        members[first:n] = np.sort(members[first:n])
        starts.append(n)
    return members[:n], np.array(starts, np.int64)


def find_frontiers(
    cells: NDArray[np.uint8],
    traversable: NDArray[np.bool_],
    distance_m: NDArray[np.float64],
    resolution_m: float,
    min_size_m: float = MIN_FRONTIER_SIZE_M,
) -> list[FrontierCluster]:
    """Reachable frontier clusters of an internal map; ``distance_m`` is the robot's geodesic field."""
    if cells.size == 0:
        return []
    flat, starts = _groups(frontier_mask(cells).ravel(), cells.shape[1])
    if len(flat) == 0:
        return []
    rc = np.stack(np.divmod(flat, cells.shape[1]), axis=-1)
    dist = np.where(traversable.ravel()[flat], distance_m.ravel()[flat], np.inf)
    splits = starts[1:-1]
    min_cells = min_size_m / resolution_m - 1e-9
    clusters = []
    for members, d in zip(np.split(rc, splits), np.split(dist, splits), strict=True):
        reachable = np.isfinite(d)
        if len(members) < min_cells or not reachable.any():
            continue
        centroid = members.mean(axis=0)
        cand = members[reachable]
        k = int(np.argmin(((cand - centroid) ** 2).sum(axis=1)))
        clusters.append(
            FrontierCluster(members, centroid, len(members) * resolution_m, cand[k], float(d[reachable][k]))
        )
    return clusters
