"""Frontier extraction and clustering on hand-drawn internal maps (SPEC §6, explore_lite).

Maps are drawn as text, **row 0 first** (row 0 is the minimum y): ``.`` free, ``#`` occupied,
``?`` unknown. Traversability is the internal-map rule (only known obstacles block), so a free
cell is traversable unless one of its 8 neighbours is occupied.
"""

from __future__ import annotations

import numpy as np
import pytest

from alcon.planning.frontiers import find_frontiers, frontier_mask
from alcon.world.geodesic import GridGraph
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.traversability import traversable_mask

RES = 0.1


def parse(rows: list[str]) -> np.ndarray:
    lut = {".": FREE, "#": OCCUPIED, "?": UNKNOWN}
    assert len({len(r) for r in rows}) == 1
    return np.array([[lut[ch] for ch in row] for row in rows], dtype=np.uint8)


# A 7 x 5 free room (rows 2..8, cols 2..6). Walls: row 1 and row 9 (cols 1..7), col 1 except
# a 4-cell unknown gap at rows 4..7. The east side (col 7, rows 2..8) is unknown.
ROOM = [
    "????????????",  # 0
    "?#######????",  # 1
    "?#.....?????",  # 2
    "?#.....?????",  # 3
    "??.....?????",  # 4
    "??.....?????",  # 5
    "??.....?????",  # 6
    "??.....?????",  # 7
    "?#.....?????",  # 8
    "?#######????",  # 9
    "????????????",  # 10
    "????????????",  # 11
]


def frontiers_of(rows: list[str], robot: tuple[int, int], min_size_m: float = 0.5):
    cells = parse(rows)
    trav = traversable_mask(Grid.from_cells(cells), unknown_blocks=False)
    field = GridGraph.build(trav, RES).field(np.array([robot]))
    return find_frontiers(cells, trav, field.distance_m, RES, min_size_m)


def test_frontier_mask_is_free_cells_with_an_unknown_4_neighbour() -> None:
    mask = frontier_mask(parse(ROOM))
    expected = {(r, 6) for r in range(2, 9)} | {(r, 2) for r in range(4, 8)}
    assert {tuple(c) for c in np.argwhere(mask).tolist()} == expected
    # (2, 6) touches unknown (2, 7) east; (3, 2) touches unknown (4, 1) only diagonally: not a frontier.
    assert mask[2, 6] and not mask[3, 2]


def test_frontier_clusters_sizes_and_goal() -> None:
    (east,) = frontiers_of(ROOM, robot=(5, 4))  # the west gap has 4 cells = 0.4 m < 0.5 m: dropped
    assert sorted(map(tuple, east.cells.tolist())) == [(r, 6) for r in range(2, 9)]
    assert east.size_m == pytest.approx(0.7)
    assert east.centroid.tolist() == [5.0, 6.0]
    # Traversable east cells are rows 3..7 (rows 2 and 8 touch the walls); the centroid cell (5, 6) is one.
    assert tuple(east.goal) == (5, 6)
    assert east.distance_m == pytest.approx(0.2)


def test_a_five_cell_frontier_is_kept() -> None:
    rows = list(ROOM)
    rows[3] = "??.....?????"  # the west gap now spans rows 3..7: 5 cells = 0.5 m
    found = frontiers_of(rows, robot=(5, 4))
    assert len(found) == 2
    west = min(found, key=lambda f: f.centroid[1])
    assert sorted(map(tuple, west.cells.tolist())) == [(r, 2) for r in range(3, 8)]
    assert west.size_m == pytest.approx(0.5)
    assert west.centroid.tolist() == [5.0, 2.0]
    assert tuple(west.goal) == (5, 2)
    assert west.distance_m == pytest.approx(0.2)


def test_min_size_is_a_parameter() -> None:
    assert len(frontiers_of(ROOM, robot=(5, 4), min_size_m=0.4)) == 2
    assert len(frontiers_of(ROOM, robot=(5, 4), min_size_m=0.8)) == 0


def test_goal_is_the_reachable_cell_nearest_the_centroid() -> None:
    # The frontier is col 6, rows 2..8 again, but the robot's side is cut: an occupied cell at
    # (4, 5) removes (3..5, 4..6) from the traversable cells, so (5, 6) is no longer traversable.
    rows = list(ROOM)
    rows[4] = "??...#.?????"
    (east,) = frontiers_of(rows, robot=(7, 3))
    assert east.size_m == pytest.approx(0.7)  # (4, 6) is still a frontier cell; only the free cells count
    # Traversable frontier cells: rows 6 and 7 (row 3..5 are next to the obstacle, rows 2 and 8 to walls).
    # Centroid (5, 6): (6, 6) is nearest.
    assert tuple(east.goal) == (6, 6)
    assert east.distance_m == pytest.approx(0.2 + 0.1 * 2**0.5)  # (7,3) -> (6,6): 2 straight + 1 diagonal


def test_unreachable_clusters_are_dropped() -> None:
    # Two rooms: the west one fully walled (no frontier), the east one open on its east side
    # (a 5-cell frontier at col 16). Seen from the west room that frontier is unreachable.
    rows = [
        "???????????????????",
        "?#######???#######?",
        "?#.....#???#.....??",
        "?#.....#???#.....??",
        "?#.....#???#.....??",
        "?#.....#???#.....??",
        "?#.....#???#.....??",
        "?#######???#######?",
        "???????????????????",
    ]
    cells = parse(rows)
    trav = traversable_mask(Grid.from_cells(cells), unknown_blocks=False)
    graph = GridGraph.build(trav, RES)
    # The west room is closed: no frontier at all. The east one has a 5-cell frontier at col 16.
    from_west = find_frontiers(cells, trav, graph.field(np.array([[4, 4]])).distance_m, RES)
    assert from_west == []
    (f,) = find_frontiers(cells, trav, graph.field(np.array([[4, 14]])).distance_m, RES)
    assert sorted(map(tuple, f.cells.tolist())) == [(r, 16) for r in range(2, 7)]
    assert tuple(f.goal) == (4, 16) and f.distance_m == pytest.approx(0.2)


def test_clusters_join_by_eight_connectivity() -> None:
    # Free below the diagonal (col <= row), unknown above: the frontier is the diagonal itself,
    # 7 cells that touch only at corners. 4-connectivity would give 7 one-cell clusters (dropped).
    cells = np.full((7, 7), UNKNOWN, dtype=np.uint8)
    rows, cols = np.mgrid[0:7, 0:7]
    cells[cols <= rows] = FREE
    trav = traversable_mask(Grid.from_cells(cells), unknown_blocks=False)
    field = GridGraph.build(trav, RES).field(np.array([[6, 0]]))
    (diag,) = find_frontiers(cells, trav, field.distance_m, RES)
    assert sorted(map(tuple, diag.cells.tolist())) == [(k, k) for k in range(7)]
    assert diag.size_m == pytest.approx(0.7)
    assert diag.centroid.tolist() == [3.0, 3.0]
    assert tuple(diag.goal) == (3, 3)
    assert diag.distance_m == pytest.approx(3 * 0.1 * 2**0.5)  # (6,0) -> (3,3): 3 diagonal steps


def test_nothing_known_means_no_frontier() -> None:
    cells = np.full((5, 5), UNKNOWN, dtype=np.uint8)
    trav = np.zeros((5, 5), dtype=bool)
    assert find_frontiers(cells, trav, np.full((5, 5), np.inf), RES) == []


def test_grouping_matches_scipy_labels_on_random_masks() -> None:
    from scipy import ndimage

    from alcon.planning.frontiers import _groups

    rng = np.random.default_rng(1)
    for _ in range(40):
        mask = rng.random((int(rng.integers(1, 40)), int(rng.integers(1, 40)))) < rng.uniform(0.05, 0.6)
        labels, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
        flat, starts = _groups(mask.ravel().copy(), mask.shape[1])
        assert len(starts) == n + 1 and starts[-1] == mask.sum()
        for k in range(n):
            assert flat[starts[k] : starts[k + 1]].tolist() == np.flatnonzero(labels == k + 1).tolist()
