"""Scan integration on hand-made scans: exact cells, log-odds and the trinary grid."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, GridFrame
from alcon.world.scan_map import ScanMapConfig, integrate_scans, occupancy_grid, scan_grid

HIT, MISS = ScanMapConfig().log_odds_hit, ScanMapConfig().log_odds_miss


def test_one_scan_in_a_square_room_gives_known_cells() -> None:
    # A 2.1 m square frame; the laser stands at the centre of cell (10, 10) = (1.05, 1.05) m,
    # facing +x, and four beams of 0.9 m hit the walls of a square room in cells (10, 19),
    # (19, 10), (10, 1) and (1, 10).
    frame = GridFrame((21, 21), 0.1, (0.0, 0.0))
    grid = scan_grid(frame, [[1.05, 1.05, 0.0]], [[0.9, 0.9, 0.9, 0.9]], np.radians([0, 90, 180, 270]), 10.0)
    want = np.full((21, 21), UNKNOWN, np.uint8)
    want[10, 2:19] = FREE
    want[2:19, 10] = FREE
    want[10, 19] = want[19, 10] = want[10, 1] = want[1, 10] = OCCUPIED
    np.testing.assert_array_equal(grid.cells, want)


def test_full_scan_of_a_square_room_marks_its_walls_and_nothing_outside() -> None:
    # Room walls at x, y = 0.05 and 2.05 (cell centres of rows/cols 0 and 20); a 361-beam 360° scan
    # from (1.05, 1.05) with the exact range to the walls along each beam.
    frame = GridFrame((25, 25), 0.1, (-0.2, -0.2))
    angles = np.radians(np.arange(361) * 1.0 - 180.0)
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (2.05 - 1.05) / c, np.where(c < 0, (0.05 - 1.05) / c, np.inf))
        ty = np.where(s > 0, (2.05 - 1.05) / s, np.where(s < 0, (0.05 - 1.05) / s, np.inf))
    ranges = np.minimum(tx, ty)[None, :]
    grid = scan_grid(frame, [[1.05, 1.05, 0.0]], ranges, angles, 10.0)
    rows, cols = np.nonzero(grid.cells == OCCUPIED)
    # frame cell (r, c) covers y in [-0.2 + 0.1 r, ...): the walls are rows/cols 2 and 22
    on_wall = (rows == 2) | (rows == 22) | (cols == 2) | (cols == 22)
    assert on_wall.all() and len(rows) > 60
    inside = np.zeros(frame.shape, bool)
    inside[2:23, 2:23] = True
    assert not (grid.cells[~inside] != UNKNOWN).any()
    assert grid.cells[12, 3:22].tolist() == [FREE] * 19  # the 180° and 0° beams along row 12
    assert (grid.cells[3:22, 3:22] == FREE).mean() > 0.95


def test_a_beam_crosses_exactly_the_cells_of_its_segment() -> None:
    # From the centre of cell (0, 0), toward (+2, +1) cells: x crosses cell edges at t = 1/8, 3/8,
    # 5/8, 7/8 and y at t = 1/4, 3/4 of the segment, so the cells are (0,0) (0,1) (1,1) (1,2) (1,3)
    # (2,3), then the end cell (2,4).
    frame = GridFrame((4, 6), 0.1, (0.0, 0.0))
    length = math.hypot(0.4, 0.2)
    log_odds = integrate_scans(frame, [[0.05, 0.05, math.atan2(1, 2)]], [[length]], [0.0], 10.0)
    want = np.zeros((4, 6), np.float32)
    for r, c in ((0, 0), (0, 1), (1, 1), (1, 2), (1, 3), (2, 3)):
        want[r, c] = MISS
    want[2, 4] = HIT
    np.testing.assert_allclose(log_odds, want, rtol=1e-6)


def test_within_a_scan_hits_come_first_and_each_cell_is_updated_once() -> None:
    # Two beams of one scan along +x: the short one hits cell (0, 3), the long one passes through it.
    frame = GridFrame((1, 8), 0.1, (0.0, 0.0))
    log_odds = integrate_scans(frame, [[0.05, 0.05, 0.0]], [[0.3, 0.6]], [0.0, 0.0], 10.0)
    np.testing.assert_allclose(log_odds[0], [MISS, MISS, MISS, HIT, MISS, MISS, HIT, 0.0], rtol=1e-6)
    # Two scans: the long beam now clears the short one's hit.
    log_odds = integrate_scans(frame, [[0.05, 0.05, 0.0]] * 2, [[0.3], [0.6]], [0.0], 10.0)
    assert log_odds[0, 3] == pytest.approx(HIT + MISS)


def test_log_odds_are_clamped() -> None:
    frame = GridFrame((1, 5), 0.1, (0.0, 0.0))
    log_odds = integrate_scans(frame, [[0.05, 0.05, 0.0]] * 10, [[0.3]] * 10, [0.0], 10.0)
    np.testing.assert_allclose(log_odds[0], [-2.0, -2.0, -2.0, 3.5, 0.0])
    grid = occupancy_grid(log_odds, frame)
    assert grid.cells[0].tolist() == [FREE, FREE, FREE, OCCUPIED, UNKNOWN]


def test_misses_usable_range_and_skipped_beams() -> None:
    frame = GridFrame((1, 12), 0.1, (0.0, 0.0))
    pose = [[0.05, 0.05, 0.0]]
    # A no-return (range = max range 0.5 m) clears all its cells, its end cell too.
    row = integrate_scans(frame, pose, [[0.5]], [0.0], 0.5)[0]
    np.testing.assert_allclose(row, [MISS] * 6 + [0.0] * 6, rtol=1e-6)
    # ... unless no-return beams are skipped.
    assert not integrate_scans(frame, pose, [[0.5]], [0.0], 0.5, ScanMapConfig(no_return_clears=False)).any()
    # A hit beyond the usable range clears up to it and marks no hit.
    row = integrate_scans(frame, pose, [[0.9]], [0.0], 10.0, ScanMapConfig(usable_range_m=0.3))[0]
    np.testing.assert_allclose(row, [MISS] * 4 + [0.0] * 8, rtol=1e-6)
    # Range 0 (no reading) and NaN are skipped.
    assert not integrate_scans(frame, pose, [[0.0]], [0.0], 10.0).any()
    assert not integrate_scans(frame, pose, [[np.nan]], [0.0], 10.0).any()


def test_beams_are_clipped_to_the_frame() -> None:
    # The laser stands 0.5 m left of the frame; its beam enters at x = 0 and hits cell (0, 2).
    frame = GridFrame((1, 4), 0.1, (0.0, 0.0))
    row = integrate_scans(frame, [[-0.5, 0.05, 0.0]], [[0.75]], [0.0], 10.0)[0]
    np.testing.assert_allclose(row, [MISS, MISS, HIT, 0.0], rtol=1e-6)
    # A beam whose end lies outside clears what it crosses and marks no hit.
    row = integrate_scans(frame, [[0.05, 0.05, 0.0]], [[2.0]], [0.0], 10.0)[0]
    np.testing.assert_allclose(row, [MISS] * 4, rtol=1e-6)
    with pytest.raises(ValueError, match="ranges must be"):
        integrate_scans(frame, [[0.05, 0.05, 0.0]], [[1.0, 2.0]], [0.0], 10.0)
