"""The internal map on the planning grid: the frame, block updates and the known box (SPEC §14).

The internal map is 30 x 60 cells of 0.1 m at the origin (x 0..6 m, y 0..3 m), known on rows
10..19 x columns 10..49 (free) with walls on rows 9 and 20; the prior map is 20 x 20 cells of
0.1 m at (-1.0, 0.5) m (x -1..1 m, y 0.5..2.5 m).
"""

from __future__ import annotations

import numpy as np
import pytest

from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid, GridFrame
from alcon.world.map_io import RosMap, grid_to_rosmap
from alcon.world.occupancy import OccupancyMap, read_occupancy
from alcon.world.planning_map import PlanningMap, changed_rows


def corridor() -> np.ndarray:
    cells = np.full((30, 60), UNKNOWN, np.uint8)
    cells[9, 5:55] = OCCUPIED
    cells[20, 5:55] = OCCUPIED
    cells[10:20, 10:50] = FREE
    return cells


def occupancy(cells: np.ndarray, resolution_m: float = 0.1, origin_xy: tuple[float, float] = (0.0, 0.0)) -> OccupancyMap:
    return read_occupancy(grid_to_rosmap(Grid.from_cells(cells, resolution_m, origin_xy)))


PRIOR = occupancy(np.full((20, 20), FREE, np.uint8), 0.1, (-1.0, 0.5))


def test_changed_rows_are_found_eight_cells_at_a_time() -> None:
    a = np.zeros((5, 7), np.int8)  # 35 cells: four 8-cell words and a 3-cell tail
    assert changed_rows(a, a.copy()) is None
    b = a.copy()
    b[3, 5] = 100  # cell 26, in the word of cells 24..31, which reaches row 4 (cells 28..34)
    assert changed_rows(a, b) == (3, 5)
    b[0, 0] = -1
    assert changed_rows(a, b) == (0, 5)
    b = a.copy()
    b[3, 2] = 100  # cell 23, in the word of cells 16..23: rows 2 and 3
    assert changed_rows(a, b) == (2, 4)
    c = a.copy()
    c[4, 6] = 100  # the last cell, in the tail
    assert changed_rows(a, c) == (4, 5)


def test_the_frame_covers_both_maps_on_the_internal_maps_lattice_and_grows_with_a_margin() -> None:
    pm = PlanningMap(0.1, 1.0)
    assert pm.fit(occupancy(corridor()), PRIOR) == (0, 0)
    assert pm.frame == GridFrame((30, 70), 0.1, (-1.0, 0.0))  # x -1..6 m, y 0..3 m
    assert pm.fit(occupancy(corridor()), PRIOR) is None  # it stands
    wider = np.full((30, 80), UNKNOWN, np.uint8)
    wider[:, 20:] = corridor()  # x -2..6 m: 1 m past the frame's west edge
    shift = pm.fit(occupancy(wider, 0.1, (-2.0, 0.0)), PRIOR)
    # Grown to x -3..7 m, y -1..4 m: the old cell (0, 0) at (-1, 0) m is now (10, 20).
    assert shift == (10, 20) and pm.frame.shape == (50, 100)
    assert pm.frame.origin_xy == pytest.approx((-3.0, -1.0))


def test_an_update_writes_only_what_changed_and_matches_a_full_resample() -> None:
    fine = np.repeat(np.repeat(corridor(), 2, axis=0), 2, axis=1)  # 0.05 m cells
    pm = PlanningMap(0.1, 5.0)
    pm.fit(occupancy(fine, 0.05), PRIOR)
    pm.update(occupancy(fine, 0.05))
    assert pm.grid is not None
    assert (pm.grid.cells[:, 10:] == corridor()).all() and (pm.grid.cells[:, :10] == UNKNOWN).all()
    # Known: rows 9..20, columns 10+5 .. 10+54 of the planning grid; the window adds 2 cells.
    assert pm.known.window() == (slice(7, 23), slice(13, 67))
    fine[20:40, 100:104] = FREE  # the corridor opens 0.2 m further east ...
    fine[41, 100] = OCCUPIED  # ... and one fine cell of wall shows up beyond it
    pm.update(occupancy(fine, 0.05))
    fresh = PlanningMap(0.1, 5.0)
    fresh.fit(occupancy(fine, 0.05), PRIOR)
    fresh.update(occupancy(fine, 0.05))
    assert fresh.grid is not None and (pm.grid.cells == fresh.grid.cells).all()
    assert pm.grid.cells[20, 60] == OCCUPIED and pm.grid.cells[15, 61] == FREE
    assert pm.known.window() == fresh.known.window()


def test_the_prior_is_resampled_whole_onto_the_frame() -> None:
    pm = PlanningMap(0.1, 5.0)
    pm.fit(occupancy(corridor()), PRIOR)
    cells = pm.resample(PRIOR)
    assert cells.shape == (30, 70)
    assert (cells[5:25, 0:20] == FREE).all() and (cells[:5] == UNKNOWN).all() and (cells[:, 20:] == UNKNOWN).all()


def test_a_planning_cell_maps_back_to_a_free_cell_of_the_given_map() -> None:
    # Planning cell (1, 1) covers the 0.05 m cells rows 2..3 x columns 2..3, centred (0.15, 0.15) m.
    data = np.full((8, 8), 100, np.int8)
    data[3, 2] = 0  # the one free one: centre (0.125, 0.175) m
    m = read_occupancy(RosMap(data, 0.05, (0.0, 0.0, 0.0)))
    pm = PlanningMap(0.1, 5.0)
    pm.fit(m, m)
    assert pm.map_cell_centre(m, (1, 1)) == pytest.approx((0.125, 0.175))
    walled = read_occupancy(RosMap(np.full((8, 8), 100, np.int8), 0.05, (0.0, 0.0, 0.0)))
    assert pm.map_cell_centre(walled, (1, 1)) == pytest.approx((0.175, 0.175))  # the cell holding the centre
    same = occupancy(corridor())
    pm = PlanningMap(0.1, 5.0)
    pm.fit(same, same)
    assert pm.map_cell_centre(same, (14, 10)) == pytest.approx((1.05, 1.45))  # one frame: the centre itself
