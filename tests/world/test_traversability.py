"""Traversability (robot radius 0.18 m) and the main component, counted by hand (SPEC §2).

With 0.1 m cells, a cell is traversable when it is free and every blocking cell is at least
0.18 m away centre to centre. Lattice distances below 0.18 m are 0, 0.1 and 0.1414, so a
blocking cell removes exactly its 3 x 3 neighbourhood: a cell two cells (0.2 m) away survives.
"""

from __future__ import annotations

import numpy as np
import pytest

from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.traversability import (
    ROBOT_RADIUS_M,
    clearance_m,
    main_component,
    robot_footprint,
    traversable_mask,
)


def open_grid() -> np.ndarray:
    """20 x 20: an unknown border ring, 18 x 18 free inside."""
    cells = np.full((20, 20), UNKNOWN, dtype=np.uint8)
    cells[1:-1, 1:-1] = FREE
    return cells


def test_robot_radius_is_the_papers() -> None:
    assert ROBOT_RADIUS_M == 0.18


def test_open_grid_with_unknown_border() -> None:
    mask = traversable_mask(Grid.from_cells(open_grid()))
    # Rows/cols 1 and 18 touch the unknown border; 2..17 survive: 16 x 16.
    assert mask.sum() == 256
    expected = np.zeros((20, 20), dtype=bool)
    expected[2:18, 2:18] = True
    assert (mask == expected).all()


def test_one_occupied_cell_removes_its_three_by_three_neighbourhood() -> None:
    cells = open_grid()
    cells[10, 10] = OCCUPIED
    mask = traversable_mask(Grid.from_cells(cells))
    assert mask.sum() == 256 - 9
    assert not mask[9:12, 9:12].any()
    # 0.2 m straight and 0.2236 m knight's move away: traversable.
    for cell in [(8, 10), (12, 10), (10, 8), (10, 12), (8, 9), (11, 12), (8, 8)]:
        assert mask[cell], cell


def test_traversable_is_exactly_clearance_at_least_the_radius() -> None:
    cells = open_grid()
    cells[10, 10] = OCCUPIED
    cells[4, 5] = OCCUPIED
    cells[14, 3] = UNKNOWN
    grid = Grid.from_cells(cells)
    clear = clearance_m(cells != FREE, 0.1)
    expected = (cells == FREE) & (clear >= 0.18)
    assert (traversable_mask(grid) == expected).all()
    # By hand: 256 minus 9 for (10,10), 9 for (4,5) and the unknown (14,3) hides row 13..15 x col 2..4 (9).
    assert expected.sum() == 256 - 27


def test_unknown_does_not_block_when_told_so() -> None:
    cells = open_grid()
    cells[10, 10] = OCCUPIED
    mask = traversable_mask(Grid.from_cells(cells), unknown_blocks=False)
    # All 18 x 18 free cells except the 3 x 3 around the obstacle; unknown cells are never traversable.
    assert mask.sum() == 18 * 18 - 9
    assert mask[1, 1] and mask[1, 18] and mask[18, 18]
    assert not mask[0, :].any()


def test_free_cells_only() -> None:
    cells = np.full((7, 7), OCCUPIED, dtype=np.uint8)
    mask = traversable_mask(Grid.from_cells(cells), unknown_blocks=False)
    assert not mask.any()
    cells = np.full((7, 7), FREE, dtype=np.uint8)
    assert traversable_mask(Grid.from_cells(cells)).all()  # nothing blocks at all


def test_robot_footprint_is_the_three_by_three_block() -> None:
    fp = robot_footprint(0.18, 0.1)
    assert fp.shape == (5, 5)
    assert fp.sum() == 9
    assert fp[1:4, 1:4].all()
    assert robot_footprint(0.25, 0.1).sum() == 21  # distances < 2.5 cells: 9 + 4 (dist 2) + 8 (dist sqrt5)


def test_main_component_picks_the_largest() -> None:
    mask = np.zeros((10, 12), dtype=bool)
    mask[0:3, 0:3] = True  # 9 cells
    mask[6:10, 6:12] = True  # 24 cells
    mask[0, 10] = True  # 1 cell
    main = main_component(mask)
    assert main.sum() == 24
    assert main[6:10, 6:12].all()
    assert not main[0:3, 0:3].any() and not main[0, 10]


def test_main_component_is_eight_connected() -> None:
    mask = np.zeros((6, 6), dtype=bool)
    mask[0:2, 0:2] = True  # 4 cells
    mask[2:5, 2:5] = True  # 9 cells touching the first only at a corner
    mask[0, 5] = True
    assert main_component(mask).sum() == 13


def test_main_component_of_nothing_is_nothing() -> None:
    assert not main_component(np.zeros((4, 4), dtype=bool)).any()


def test_clearance_of_an_unblocked_grid_is_infinite() -> None:
    assert np.isinf(clearance_m(np.zeros((3, 3), dtype=bool), 0.1)).all()
    blocking = np.zeros((3, 3), dtype=bool)
    blocking[0, 0] = True
    c = clearance_m(blocking, 0.1)
    assert c[0, 0] == 0.0
    assert c[0, 2] == pytest.approx(0.2)
    assert c[2, 2] == pytest.approx(0.1 * np.hypot(2, 2))
