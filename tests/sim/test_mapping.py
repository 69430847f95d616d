"""The internal map built from observations (SPEC §3, mapping)."""

from __future__ import annotations

import math

import numpy as np

from alcon.sim.mapping import InternalMap
from alcon.sim.sensor import FovSensor
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid


def truth() -> Grid:
    """8 x 10: free, one wall column at col 6, an unknown block at rows 0..1, cols 8..9."""
    cells = np.full((8, 10), FREE, dtype=np.uint8)
    cells[:, 6] = OCCUPIED
    cells[0:2, 8:10] = UNKNOWN
    return Grid.from_cells(cells, origin_xy=(1.0, -2.0))


def test_starts_unknown_in_the_truths_frame() -> None:
    m = InternalMap(truth())
    assert m.grid.shape == (8, 10)
    assert (m.grid.cells == UNKNOWN).all()
    assert m.grid.frame == truth().frame
    assert not m.known.any()
    assert m.known_window() == (slice(0, 0), slice(0, 0))


def test_integrate_writes_the_true_values_and_returns_what_is_new() -> None:
    m = InternalMap(truth())
    first = np.array([[3, 4], [3, 5], [3, 6]])
    new = m.integrate(first)
    assert new.tolist() == first.tolist()
    assert m.grid.cells[3, 4] == FREE and m.grid.cells[3, 5] == FREE and m.grid.cells[3, 6] == OCCUPIED
    assert m.known.sum() == 3
    again = m.integrate(np.array([[3, 6], [4, 4], [3, 4]]))
    assert again.tolist() == [[4, 4]]
    assert m.known.sum() == 4
    assert len(m.integrate(np.zeros((0, 2), np.int64))) == 0


def test_truly_unknown_cells_are_mapped_as_occupied() -> None:
    m = InternalMap(truth())
    m.integrate(np.array([[0, 8], [1, 9], [2, 9]]))
    assert m.grid.cells[0, 8] == OCCUPIED and m.grid.cells[1, 9] == OCCUPIED
    assert m.grid.cells[2, 9] == FREE
    # The ground truth is not touched.
    t = truth()
    m2 = InternalMap(t)
    m2.integrate(np.array([[0, 8]]))
    assert t.cells[0, 8] == UNKNOWN


def test_known_window_is_the_bounding_box_plus_margin_clipped() -> None:
    m = InternalMap(truth())
    m.integrate(np.array([[3, 4], [5, 2]]))
    assert m.known_window() == (slice(1, 8), slice(0, 7))  # rows 3..5 +-2, cols 2..4 +-2 (clipped at 0)
    assert m.known_window(margin=0) == (slice(3, 6), slice(2, 5))
    m.integrate(np.array([[7, 9]]))
    assert m.known_window() == (slice(1, 8), slice(0, 10))


def test_a_view_maps_the_wall_and_nothing_behind_it() -> None:
    t = truth()
    m = InternalMap(t)
    sensor = FovSensor(t.cells != FREE, t.resolution_m)
    m.integrate(sensor.visible_cells((4, 2), 0.0))
    assert m.grid.cells[4, 6] == OCCUPIED  # the wall straight ahead
    assert (m.grid.cells[4, 2:6] == FREE).all()
    assert (m.grid.cells[:, 7:] == UNKNOWN).all()  # behind the wall
    assert (m.grid.cells[:, 0:2] == UNKNOWN).all()  # behind the robot
    # 360 degrees from the same cell: the whole left part (cols 0..6) becomes known.
    for k in range(9):
        m.integrate(sensor.visible_cells((4, 2), 2 * math.pi * k / 9))
    assert m.known[:, :7].all()
    assert not m.known[:, 7:].any()
    assert (m.grid.cells[:, :6] == FREE).all() and (m.grid.cells[:, 6] == OCCUPIED).all()
