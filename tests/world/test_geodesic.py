"""Geodesic distances and shortest paths on hand-made masks (SPEC §6).

Every expected distance is worked out by hand: on an 8-connected grid with sqrt(2) diagonals
and no obstacles the distance between two cells is the octile distance
``(max(dr, dc) - min(dr, dc)) + sqrt(2) * min(dr, dc)`` cells.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from alcon.world.geodesic import NO_PREDECESSOR, OFFSETS, GridGraph

RES = 0.1
SQRT2 = math.sqrt(2.0)


def octile_m(a: tuple[int, int], b: tuple[int, int], res: float = RES) -> float:
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return ((max(dr, dc) - min(dr, dc)) + SQRT2 * min(dr, dc)) * res


def path_length_m(path: np.ndarray, res: float = RES) -> float:
    steps = np.diff(path, axis=0)
    return float(np.hypot(steps[:, 0], steps[:, 1]).sum() * res)


def assert_connected_path(path: np.ndarray, mask: np.ndarray) -> None:
    steps = np.abs(np.diff(path, axis=0))
    assert (steps.max(axis=1) == 1).all(), "every step moves to one of the 8 neighbours"
    assert mask[path[:, 0], path[:, 1]].all(), "the path stays on the mask"


def test_open_grid_distance_is_the_octile_distance() -> None:
    mask = np.ones((10, 10), dtype=bool)
    field = GridGraph.build(mask, RES).field(np.array([[0, 0]]))
    # (0,0) -> (3,4): one straight step and three diagonals.
    assert field.distance_m[3, 4] == pytest.approx((1 + 3 * SQRT2) * 0.1, abs=1e-12)
    assert field.distance_m[3, 4] == pytest.approx(0.5242640687119285, abs=1e-12)
    assert field.distance_m[0, 0] == 0.0
    assert field.distance_m[0, 9] == pytest.approx(0.9, abs=1e-12)
    assert field.distance_m[9, 9] == pytest.approx(9 * SQRT2 * 0.1, abs=1e-12)
    for r in range(10):
        for c in range(10):
            assert field.distance_m[r, c] == pytest.approx(octile_m((0, 0), (r, c)), abs=1e-12)


def test_resolution_scales_the_distances() -> None:
    mask = np.ones((6, 6), dtype=bool)
    field = GridGraph.build(mask, 0.05).field(np.array([[0, 0]]))
    assert field.distance_m[3, 4] == pytest.approx((1 + 3 * SQRT2) * 0.05, abs=1e-12)


def wall_with_gap() -> np.ndarray:
    """11 x 11 open mask with a wall in column 5, rows 0..9: the only gap is cell (10, 5)."""
    mask = np.ones((11, 11), dtype=bool)
    mask[0:10, 5] = False
    return mask


def test_wall_with_a_gap_forces_the_detour_through_the_gap() -> None:
    mask = wall_with_gap()
    field = GridGraph.build(mask, RES).field(np.array([[0, 0]]))
    # Every path to the far side passes the gap (10, 5): octile (0,0)->(10,5) is 5 + 5 sqrt2 cells,
    # and (10,5)->(0,10) is the same again; without the wall it would be 10 cells.
    expected = (10 + 10 * SQRT2) * RES
    assert field.distance_m[0, 10] == pytest.approx(expected, abs=1e-9)
    assert field.distance_m[0, 10] == pytest.approx(2.414213562373095, abs=1e-9)
    assert field.distance_m[10, 5] == pytest.approx((5 + 5 * SQRT2) * RES, abs=1e-9)
    # Same side of the wall: unchanged octile distance.
    assert field.distance_m[4, 3] == pytest.approx(octile_m((0, 0), (4, 3)), abs=1e-12)
    # Wall cells are not nodes.
    assert np.isinf(field.distance_m[0, 5]) and np.isinf(field.distance_m[9, 5])


def test_a_closed_wall_makes_the_far_side_unreachable() -> None:
    mask = wall_with_gap()
    mask[10, 5] = False
    field = GridGraph.build(mask, RES).field(np.array([[0, 0]]))
    assert np.isinf(field.distance_m[:, 6:]).all()
    assert np.isfinite(field.distance_m[:, :5]).all()
    assert len(field.path_from_source((0, 10))) == 0


def test_path_from_source_is_connected_and_its_length_is_the_distance() -> None:
    mask = wall_with_gap()
    field = GridGraph.build(mask, RES).field(np.array([[0, 0]]))
    path = field.path_from_source((0, 10))
    assert tuple(path[0]) == (0, 0)
    assert tuple(path[-1]) == (0, 10)
    assert_connected_path(path, mask)
    assert (10, 5) in {tuple(p) for p in path}
    assert path_length_m(path) == pytest.approx(field.distance_m[0, 10], abs=1e-9)
    # The shortest path has 10 straight + 10 diagonal cell steps at most 20 + 1 cells long.
    assert len(path) == 21


def test_path_to_the_source_itself_is_one_cell() -> None:
    mask = np.ones((5, 5), dtype=bool)
    field = GridGraph.build(mask, RES).field(np.array([[2, 2]]))
    path = field.path_from_source((2, 2))
    assert path.tolist() == [[2, 2]]


def test_multi_source_takes_the_nearest_source() -> None:
    mask = np.ones((11, 11), dtype=bool)
    sources = np.array([[0, 0], [10, 10]])
    field = GridGraph.build(mask, RES).field(sources)
    for cell in [(2, 9), (9, 1), (5, 5), (0, 10), (7, 8), (1, 1)]:
        expected = min(octile_m(tuple(s), cell) for s in sources)
        assert field.distance_m[cell] == pytest.approx(expected, abs=1e-12)
    assert field.distance_m[0, 0] == 0.0 and field.distance_m[10, 10] == 0.0
    # (7, 8) is nearer (10, 10): the path starts there.
    path = field.path_from_source((7, 8))
    assert tuple(path[0]) == (10, 10)
    assert path_length_m(path) == pytest.approx(octile_m((10, 10), (7, 8)), abs=1e-12)


def test_sources_off_the_mask_are_ignored() -> None:
    mask = wall_with_gap()
    field = GridGraph.build(mask, RES).field(np.array([[0, 5], [0, 0]]))  # (0, 5) is wall
    assert field.distance_m[0, 1] == pytest.approx(0.1)
    none = GridGraph.build(mask, RES).field(np.array([[0, 5]]))
    assert np.isinf(none.distance_m).all()


def test_at_returns_inf_outside_the_grid_and_limit_cuts_the_search() -> None:
    mask = np.ones((1, 30), dtype=bool)
    graph = GridGraph.build(mask, RES)
    field = graph.field(np.array([[0, 0]]))
    got = field.at(np.array([[0, 12], [0, -1], [0, 30], [1, 0]]))
    assert got[0] == pytest.approx(1.2)
    assert np.isinf(got[1:]).all()
    limited = graph.field(np.array([[0, 0]]), limit_m=1.05)
    assert limited.distance_m[0, 10] == pytest.approx(1.0)
    assert np.isinf(limited.distance_m[0, 11])


def test_step_lengths_are_metric() -> None:
    graph = GridGraph.build(np.ones((2, 2), dtype=bool), RES)
    assert graph.step_m.tolist() == pytest.approx([0.1 * SQRT2, 0.1, 0.1 * SQRT2, 0.1, 0.1, 0.1 * SQRT2, 0.1, 0.1 * SQRT2])
    field = graph.field(np.array([[0, 0]]))
    assert field.distance_m.ravel().tolist() == pytest.approx([0.0, 0.1, 0.1, 0.1 * SQRT2])


def test_ties_between_equal_paths_go_to_the_earlier_offset() -> None:
    # On an open 3 x 3 grid from (0,0), (2,2) has one shortest path, the diagonal. (1,2) has two:
    # through (0,1) (an axis step, then a diagonal, offset (-1,-1) from (1,2)) and through (1,1)
    # (a diagonal, then an axis step, offset (0,-1)). Both sums are the same float, 0.1 + 0.1*sqrt2;
    # (0,2) is not on one (0.2 + 0.1). Offset (-1,-1) comes first in OFFSETS, so (0,1) wins.
    field = GridGraph.build(np.ones((3, 3), dtype=bool), RES).field(np.array([[0, 0]]))
    assert field.path_from_source((2, 2)).tolist() == [[0, 0], [1, 1], [2, 2]]
    assert OFFSETS[int(field.predecessor[1, 2])] == (-1, -1)
    assert field.path_from_source((1, 2)).tolist() == [[0, 0], [0, 1], [1, 2]]
    assert field.path_from_source((2, 0)).tolist() == [[0, 0], [1, 0], [2, 0]]
    assert field.predecessor[0, 0] == NO_PREDECESSOR


def _scipy_distances(mask: np.ndarray, res: float, sources: np.ndarray, limit_m: float) -> np.ndarray:
    """The same search through scipy's Dijkstra on an explicit CSR graph (the reference)."""
    rows, cols = mask.shape
    node = np.full(mask.shape, -1, np.int64)
    flat = np.flatnonzero(mask)
    node.ravel()[flat] = np.arange(len(flat))
    r, c = np.divmod(flat, cols)
    src, dst, weight = [], [], []
    for dr, dc in OFFSETS:
        rr, cc = r + dr, c + dc
        ok = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
        ok[ok] &= mask[rr[ok], cc[ok]]
        src.append(node.ravel()[flat[ok]])
        dst.append(node[rr[ok], cc[ok]])
        weight.append(np.full(int(ok.sum()), math.hypot(dr, dc) * res))
    graph = csr_matrix((np.concatenate(weight), (np.concatenate(src), np.concatenate(dst))), shape=(len(flat),) * 2)
    nodes = node[sources[:, 0], sources[:, 1]]
    d = dijkstra(graph, indices=np.unique(nodes[nodes >= 0]), min_only=True, limit=limit_m)
    out = np.full(mask.shape, np.inf)
    out.ravel()[flat] = d
    return out


def _canonical_predecessor(distance_m: np.ndarray, res: float) -> np.ndarray:
    """Per cell, the first offset whose neighbour lies on a shortest path to it (-1 if none)."""
    rows, cols = distance_m.shape
    padded = np.pad(distance_m, 1, constant_values=np.inf)
    out = np.full(distance_m.shape, NO_PREDECESSOR, np.int64)
    for k in range(7, -1, -1):
        dr, dc = OFFSETS[k]
        before = padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols] + math.hypot(dr, dc) * res
        out[np.isfinite(distance_m) & (before == distance_m)] = k
    return out


def test_the_kernel_gives_scipys_distances_bit_for_bit_and_the_canonical_paths() -> None:
    rng = np.random.default_rng(0)
    for _ in range(60):
        mask = rng.random((int(rng.integers(1, 30)), int(rng.integers(1, 30)))) < rng.uniform(0.5, 1.0)
        free = np.argwhere(mask)
        if not len(free):
            continue
        sources = free[rng.choice(len(free), size=min(len(free), int(rng.integers(1, 4))), replace=False)]
        res, limit_m = float(rng.choice([0.05, 0.1, 0.07])), float(rng.choice([np.inf, 0.5, 1.3]))
        field = GridGraph.build(mask, res).field(sources, limit_m=limit_m)
        reference = _scipy_distances(mask, res, sources, limit_m)
        assert np.array_equal(field.distance_m, reference)
        assert np.array_equal(field.predecessor.astype(np.int64), _canonical_predecessor(reference, res))
