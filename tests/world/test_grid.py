"""Grid geometry: the heading between two points and the known box (SPEC §2, §3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alcon.world.grid import KnownBox, heading_rad


def test_the_heading_points_from_one_point_to_the_other() -> None:
    assert heading_rad((1.0, 1.0), (2.0, 1.0)) == 0.0
    assert heading_rad((1.0, 1.0), (1.0, 3.0)) == pytest.approx(math.pi / 2)
    assert heading_rad((1.0, 1.0), (0.0, 1.0)) == pytest.approx(math.pi)
    assert heading_rad(np.array([0.5, 0.5]), (0.0, 0.0)) == pytest.approx(-3 * math.pi / 4)
    assert isinstance(heading_rad((0.0, 0.0), (1.0, 1.0)), float)


def test_the_known_box_grows_never_shrinks_and_its_window_is_clipped() -> None:
    box = KnownBox((10, 20))
    assert box.window() == (slice(0, 0), slice(0, 0))  # nothing known
    box.add(np.array([], np.int64), np.array([], np.int64))
    assert box.window() == (slice(0, 0), slice(0, 0))
    box.add(np.array([4, 5]), np.array([7, 3]))  # rows 4..5, columns 3..7
    assert box.window() == (slice(2, 8), slice(1, 10)) and box.window(0) == (slice(4, 6), slice(3, 8))
    known = np.zeros((3, 4), bool)
    known[2, 3] = True
    box.add_block(known, (7, 16))  # the block's cell (2, 3) is the grid's (9, 19)
    assert box.window(0) == (slice(4, 10), slice(3, 20))
    assert box.window() == (slice(2, 10), slice(1, 20))  # clipped to the 10 x 20 grid
    box.add_block(np.zeros((2, 2), bool), (0, 0))  # nothing known in it: unchanged
    assert box.window(0) == (slice(4, 10), slice(3, 20))
