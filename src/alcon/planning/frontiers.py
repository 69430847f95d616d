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
from numpy.typing import NDArray
from scipy import ndimage

from alcon.world.grid import FREE, UNKNOWN
from alcon.world.traversability import EIGHT_CONNECTED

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


def find_frontiers(
    cells: NDArray[np.uint8],
    traversable: NDArray[np.bool_],
    distance_m: NDArray[np.float64],
    resolution_m: float,
    min_size_m: float = MIN_FRONTIER_SIZE_M,
) -> list[FrontierCluster]:
    """Reachable frontier clusters of an internal map; ``distance_m`` is the robot's geodesic field."""
    labels, n = ndimage.label(frontier_mask(cells), structure=EIGHT_CONNECTED)
    if n == 0:
        return []
    idx = np.flatnonzero(labels)
    lab = labels.ravel()[idx]
    order = np.argsort(lab, kind="stable")
    idx, lab = idx[order], lab[order]
    rc = np.stack(np.unravel_index(idx, labels.shape), axis=-1)
    dist = np.where(traversable.ravel()[idx], distance_m.ravel()[idx], np.inf)
    splits = np.flatnonzero(np.diff(lab)) + 1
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
