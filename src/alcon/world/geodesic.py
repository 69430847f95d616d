"""Geodesic distances and shortest paths on a grid mask (SPEC §6).

Dijkstra with 8-connectivity and sqrt(2) diagonals, run straight on the mask by a compiled
kernel (numba): no graph is built. Only two step lengths exist, so the priority queue is two
FIFO queues, one per step length. The keys each receives never decrease, so the smaller of the
two heads is always the global minimum and no heap is needed [ours; Dial-style buckets].

Distances are exactly the float64 sums a textbook Dijkstra gives (the unique fixed point of
``d(v) = min_u d(u) + step(u, v)``), whatever order equal keys are settled in. Paths are made
equally independent of that order by one canonical rule: a cell's predecessor is the first
neighbour, in :data:`OFFSETS` order, that lies on a shortest path to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

OFFSETS: tuple[tuple[int, int], ...] = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
"""The 8 neighbour offsets ``(dr, dc)``, in the order that breaks ties between shortest paths."""

_DR = np.array([dr for dr, _ in OFFSETS], dtype=np.int64)
_DC = np.array([dc for _, dc in OFFSETS], dtype=np.int64)
_DIAGONAL = np.array([dr != 0 and dc != 0 for dr, dc in OFFSETS])
NO_PREDECESSOR: int = -1
"""Predecessor code of sources and of cells not reached."""


@njit(cache=True, nogil=True)
def _dijkstra(
    mask: NDArray[np.bool_], sources: NDArray[np.int64], step_m: NDArray[np.float64], diagonal: NDArray[np.bool_],
    dr: NDArray[np.int64], dc: NDArray[np.int64], limit_m: float, capacity: int,
    distance_m: NDArray[np.float64], predecessor: NDArray[np.int8],
) -> bool:  # pragma: no cover - compiled
    """Fill ``distance_m`` (inf-initialised) and ``predecessor`` (-1-initialised), both flat, from
    flat ``sources`` on the mask; ``predecessor`` holds the offset index toward the sources.
    Returns False, leaving the outputs unfinished, if a queue would exceed ``capacity`` entries.

    A cell is pushed only when its distance strictly drops, so the entry whose key equals its
    distance is its one live entry, and a settled cell can never be improved again: neither a
    settled flag nor a heap is needed.
    """
    rows, cols = mask.shape
    flat = mask.ravel()
    # a: keys reached by an axis step (and the sources); b: keys reached by a diagonal step
    a_cells, a_keys = np.empty(capacity, np.int64), np.empty(capacity, np.float64)
    b_cells, b_keys = np.empty(capacity, np.int64), np.empty(capacity, np.float64)
    a_head = a_tail = b_head = b_tail = 0
    for s in sources:
        if flat[s] and distance_m[s] != 0.0:
            if a_tail == capacity:
                return False
            distance_m[s] = 0.0
            a_cells[a_tail], a_keys[a_tail] = s, 0.0
            a_tail += 1
    while True:
        while a_head < a_tail and a_keys[a_head] != distance_m[a_cells[a_head]]:
            a_head += 1  # superseded by a shorter key
        while b_head < b_tail and b_keys[b_head] != distance_m[b_cells[b_head]]:
            b_head += 1
        if a_head < a_tail and (b_head == b_tail or a_keys[a_head] <= b_keys[b_head]):
            v = a_cells[a_head]
            a_head += 1
        elif b_head < b_tail:
            v = b_cells[b_head]
            b_head += 1
        else:
            return True
        d = distance_m[v]
        r = v // cols
        c = v - r * cols
        for k in range(8):
            rr, cc = r + dr[k], c + dc[k]
            if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                continue
            u = rr * cols + cc
            if not flat[u]:
                continue
            nd = d + step_m[k]
            if nd > limit_m or nd > distance_m[u]:
                continue
            back = 7 - k  # the offset from u back to v
            if nd < distance_m[u]:
                distance_m[u] = nd
                predecessor[u] = back
                if diagonal[k]:
                    if b_tail == capacity:
                        return False
                    b_cells[b_tail], b_keys[b_tail] = u, nd
                    b_tail += 1
                else:
                    if a_tail == capacity:
                        return False
                    a_cells[a_tail], a_keys[a_tail] = u, nd
                    a_tail += 1
            elif back < predecessor[u]:  # an equally short path through an earlier neighbour
                predecessor[u] = back


@dataclass(frozen=True, eq=False)
class GridGraph:
    """The 8-connected graph of the True cells of a mask, steps in metres (held as the mask itself)."""

    mask: NDArray[np.bool_]
    """Cells that are nodes."""
    resolution_m: float
    """Axis step length; a diagonal step is sqrt(2) times it."""

    @classmethod
    def build(cls, mask: NDArray[np.bool_], resolution_m: float) -> GridGraph:
        return cls(np.ascontiguousarray(mask, dtype=bool), float(resolution_m))

    @property
    def step_m(self) -> NDArray[np.float64]:
        """Length of the step to each of :data:`OFFSETS`."""
        out: NDArray[np.float64] = np.array([math.hypot(dr, dc) for dr, dc in OFFSETS]) * self.resolution_m
        return out

    def field(self, sources: ArrayLike, limit_m: float = np.inf) -> GeodesicField:
        """Distances from the nearest of ``sources`` (``(k, 2)`` cells; those off the mask are ignored),
        up to ``limit_m`` (farther cells are inf)."""
        src = np.atleast_2d(np.asarray(sources, dtype=np.int64)).reshape(-1, 2)
        rows, cols = self.mask.shape
        inside = (src[:, 0] >= 0) & (src[:, 0] < rows) & (src[:, 1] >= 0) & (src[:, 1] < cols)
        flat_sources = src[inside, 0] * cols + src[inside, 1]
        distance = np.full(rows * cols, np.inf)
        predecessor = np.full(rows * cols, NO_PREDECESSOR, dtype=np.int8)
        # A cell is pushed about once on a grid (at most 4 times per queue); the queues start at
        # the cell count plus the sources and double in the rare case that is not enough.
        capacity = self.mask.size + len(flat_sources) + 16
        while len(flat_sources) and not _dijkstra(
            self.mask, flat_sources, self.step_m, _DIAGONAL, _DR, _DC, float(limit_m), capacity, distance, predecessor
        ):
            distance.fill(np.inf)
            predecessor.fill(NO_PREDECESSOR)
            capacity *= 2
        return GeodesicField(self, distance.reshape(rows, cols), predecessor.reshape(rows, cols))


@dataclass(frozen=True, eq=False)
class GeodesicField:
    """Distance (m) from a source set to every cell, inf where unreachable."""

    graph: GridGraph
    """The graph the field was computed on."""
    distance_m: NDArray[np.float64]
    """Per-cell geodesic distance in metres."""
    predecessor: NDArray[np.int8]
    """Per cell, the index in :data:`OFFSETS` of the next cell toward the sources
    (:data:`NO_PREDECESSOR` at sources and unreached cells)."""

    def at(self, cells: ArrayLike) -> NDArray[np.float64]:
        """Distances at ``(..., 2)`` cells; inf off the grid."""
        rc = np.asarray(cells, dtype=np.int64)
        rows, cols = self.distance_m.shape
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < rows) & (rc[..., 1] >= 0) & (rc[..., 1] < cols)
        out = np.full(rc.shape[:-1], np.inf)
        out[inside] = self.distance_m[rc[..., 0][inside], rc[..., 1][inside]]
        return out

    def path_from_source(self, cell: ArrayLike) -> NDArray[np.int64]:
        """``(n, 2)`` shortest path from the nearest source to ``cell`` (inclusive); empty if unreachable."""
        r, c = (int(v) for v in np.asarray(cell))
        if not np.isfinite(self.distance_m[r, c]):
            return np.zeros((0, 2), np.int64)
        path = [(r, c)]
        k = int(self.predecessor[r, c])
        while k != NO_PREDECESSOR:
            r, c = r + OFFSETS[k][0], c + OFFSETS[k][1]
            path.append((r, c))
            k = int(self.predecessor[r, c])
        return np.array(path[::-1], dtype=np.int64)
