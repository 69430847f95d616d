"""The robot's views from its pose stream, on the planning grid (SPEC §14).

The planning grid is 30 x 60 cells of 0.1 m at the origin; the internal map of the last decision
covers x 0..6 m, y 0..3 m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.planners.pose_views import PoseViews, read_history, read_pose
from alcon.sim.robot import RobotModel
from alcon.world.grid import FREE, GridFrame
from alcon.world.map_io import RosMap
from alcon.world.occupancy import read_occupancy

FRAME = GridFrame((30, 60), 0.1, (0.0, 0.0))
MAP = read_occupancy(RosMap(np.zeros((30, 60), np.int8), 0.1, (0.0, 0.0, 0.0)))


def test_a_pose_is_three_finite_numbers() -> None:
    assert read_pose((1, 2.5, -0.5)) == (1.0, 2.5, -0.5)
    with pytest.raises(AlconError, match=r"pose must be \(x m, y m, yaw rad\)"):
        read_pose((1.0, 2.0))
    with pytest.raises(AlconError, match="pose yaw must be finite"):
        read_pose((1.0, 2.0, math.nan))
    with pytest.raises(AlconError, match=r"pose history entry 1 \(7, 1\) lies outside the internal map"):
        read_history([(1.0, 1.0, 0.0), (7.0, 1.0, 0.0)], MAP)
    assert read_history([], MAP) == []


def test_views_join_the_record_in_order_observed_history_then_the_pose() -> None:
    views = PoseViews(RobotModel())
    views.observe((0.55, 0.55, 0.0), stamp=1.0)
    views.place(FRAME)
    views.add(FRAME, [(1.05, 0.55, 0.0), (0.55, 0.55, 1.0)], (2.05, 1.55, math.pi), MAP)
    assert views.visited_cells.tolist() == [[5, 5], [5, 10], [15, 20]]  # first visits, in order
    assert views.record is not None and views.record.pending == 4
    cells = np.full(FRAME.shape, FREE, np.uint8)
    distance = views.pending(cells).array()
    assert views.record.pending == 0  # derived when read
    assert distance[5, 5] == 0.0 and distance[5, 30] == pytest.approx(2.0)  # 2 m east of (5, 10), seen facing +x
    assert np.isinf(distance[29, 59])


def test_observed_poses_must_be_on_the_last_map_and_go_forward_in_time() -> None:
    views = PoseViews(RobotModel())
    views.observe((9.0, 9.0, 0.0))  # no map yet: nothing to check it against
    views.place(FRAME)
    with pytest.warns(UserWarning, match="1 view pose"):
        views.add(FRAME, [], (1.0, 1.0, 0.0), MAP)  # (9, 9) m is off the planning grid: ignored
    assert views.visited_cells.tolist() == [[10, 10]]
    views.observe((1.0, 1.0, 0.0), stamp=5.0)
    with pytest.raises(AlconError, match="older than the last one"):
        views.observe((1.0, 1.0, 0.0), stamp=4.0)
    with pytest.raises(AlconError, match=r"pose \(7, 1\) lies outside the internal map"):
        views.observe((7.0, 1.0, 0.0))


def test_the_record_moves_with_a_grown_grid() -> None:
    views = PoseViews(RobotModel())
    views.place(FRAME)
    views.add(FRAME, [], (1.05, 1.05, 0.0), MAP)
    grown = GridFrame((40, 80), 0.1, (-1.0, -0.5))
    views.place(grown, (5, 10))
    assert views.visited_cells.tolist() == [[15, 20]]  # (1.05, 1.05) m on the grown grid
    assert views.record is not None and views.record.view_distance_m.shape == (40, 80)
