"""Geodesic distances and shortest paths on a grid mask (SPEC §6).

Dijkstra with 8-connectivity and sqrt(2) diagonals, through ``scipy.sparse.csgraph``. One
single-source (or multi-source) pass gives the distance to every cell and the predecessor
tree from which any shortest path is read back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

_OFFSETS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
_STEP_CELLS = np.array([math.hypot(dr, dc) for dr, dc in _OFFSETS])


@dataclass(frozen=True, eq=False)
class GridGraph:
    """The 8-connected graph of the True cells of a mask, edge weights in metres."""

    mask: NDArray[np.bool_]
    """Cells that are nodes."""
    node_of: NDArray[np.int64]
    """Per-cell node index, -1 off the mask."""
    cells: NDArray[np.int64]
    """``(n, 2)`` cell of each node."""
    matrix: csr_matrix
    """Symmetric adjacency in metres, one row per node."""

    @classmethod
    def build(cls, mask: NDArray[np.bool_], resolution_m: float) -> GridGraph:
        """Build the CSR graph directly, row by row, so no sort or symmetrisation is needed."""
        mask = np.ascontiguousarray(mask, dtype=bool)
        rows_n, cols_n = mask.shape
        width = cols_n + 2
        padded = np.full((rows_n + 2, width), -1, dtype=np.int32)
        inner = padded[1:-1, 1:-1]
        flat = np.flatnonzero(mask)
        n = len(flat)
        # Flat index of each node in the padded array, then one gather per neighbour offset.
        at = (flat // cols_n + 1) * width + flat % cols_n + 1
        padded.ravel()[at] = np.arange(n, dtype=np.int32)
        steps = np.array([dr * width + dc for dr, dc in _OFFSETS])
        neighbours = padded.ravel()[at[:, None] + steps[None, :]]
        valid = neighbours >= 0
        indptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.count_nonzero(valid, axis=1), out=indptr[1:])
        weights = np.broadcast_to(_STEP_CELLS * resolution_m, neighbours.shape)[valid]
        matrix = csr_matrix((weights, neighbours[valid], indptr), shape=(n, n))
        node_of = inner.astype(np.int64)
        return cls(mask, node_of, np.stack(np.divmod(flat, cols_n), axis=1), matrix)

    def field(self, sources: ArrayLike, limit_m: float = np.inf) -> GeodesicField:
        """Distances from the nearest of ``sources`` (``(k, 2)`` cells on the mask)."""
        src = np.atleast_2d(np.asarray(sources, dtype=np.int64))
        nodes = self.node_of[src[:, 0], src[:, 1]]
        nodes = np.unique(nodes[nodes >= 0])
        dist = np.full(self.mask.shape, np.inf)
        if len(nodes) == 0 or self.matrix.shape[0] == 0:
            return GeodesicField(self, dist, np.full(len(self.cells), -9999, np.int64))
        d, pred, _ = dijkstra(
            self.matrix, directed=True, indices=nodes, min_only=True,
            return_predecessors=True, limit=limit_m,
        )
        dist[self.cells[:, 0], self.cells[:, 1]] = d
        return GeodesicField(self, dist, pred)


@dataclass(frozen=True, eq=False)
class GeodesicField:
    """Distance (m) from a source set to every cell, inf where unreachable."""

    graph: GridGraph
    """The graph the field was computed on."""
    distance_m: NDArray[np.float64]
    """Per-cell geodesic distance in metres."""
    predecessor: NDArray[np.int64]
    """Per-node predecessor toward the sources (negative at sources and unreached nodes)."""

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
        node = int(self.graph.node_of[r, c])
        nodes = []
        while node >= 0:
            nodes.append(node)
            node = int(self.predecessor[node])
        return self.graph.cells[np.asarray(nodes[::-1], dtype=np.int64)]
