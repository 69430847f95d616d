"""The robot's record of its views, derived from view poses on the internal map (SPEC §3, §14)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alcon.sim.lidar import LidarConfig
from alcon.sim.robot import RobotModel
from alcon.sim.scene import Scene
from alcon.sim.sensor import FovConfig, FovSensor
from alcon.sim.views import ViewRecord, record_views
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.workspace import Workspace

EAST = 0.0


def free_map(size: int = 81) -> np.ndarray:
    return np.full((size, size), FREE, dtype=np.uint8)


def one_view(cells: np.ndarray, cell: tuple[int, int], yaw: float = EAST) -> np.ndarray:
    out = np.full(cells.shape, np.inf)
    record_views(cells, FovConfig(), 0.1, [(cell, yaw)], out)
    return out


def test_a_view_on_a_known_open_map_records_each_cells_distance() -> None:
    seen = one_view(free_map(), (40, 40))
    assert seen[40, 40] == 0.0
    assert seen[40, 60] == pytest.approx(2.0)
    assert seen[40, 72] == pytest.approx(3.2) and np.isinf(seen[40, 73])  # the range
    assert np.isinf(seen[40, 30])  # behind
    assert np.isinf(seen[60, 40])  # 90 degrees off the heading
    assert seen[47, 60] == pytest.approx(math.hypot(7, 20) * 0.1)  # 19.3 degrees off: inside the 40 degree sector
    assert np.isinf(seen[48, 60])  # 21.8 degrees off: outside


def test_unknown_cells_are_neither_seen_nor_in_the_way() -> None:
    cells = free_map()
    cells[40, 41:46] = UNKNOWN
    seen = one_view(cells, (40, 40))
    assert np.isinf(seen[40, 41:46]).all()  # the map does not know them
    assert seen[40, 50] == pytest.approx(1.0)  # the ray passes them


def test_a_known_obstacle_is_seen_and_hides_what_lies_behind_it() -> None:
    cells = free_map()
    cells[35:46, 45] = OCCUPIED
    seen = one_view(cells, (40, 40))
    assert seen[40, 45] == pytest.approx(0.5)
    assert np.isinf(seen[40, 46]) and np.isinf(seen[40, 50])


def test_the_robots_own_cell_never_blocks_its_view() -> None:
    cells = free_map()
    cells[40, 40] = OCCUPIED
    seen = one_view(cells, (40, 40))
    assert seen[40, 40] == 0.0 and seen[40, 50] == pytest.approx(1.0)
    assert cells[40, 40] == OCCUPIED  # the map is left as it was


def test_views_are_derived_on_the_map_of_the_next_update() -> None:
    record = ViewRecord((81, 81), 0.1)
    cells = free_map()
    record.add((40, 40), EAST)
    record.add((40, 40), EAST)
    record.add((40, 50), math.pi)  # at 1 m east, looking back west
    assert record.pending == 3 and np.isinf(record.view_distance_m).all()
    cells[30:51, 45] = OCCUPIED  # a wall between the two poses, mapped after the views
    record.update(cells)
    assert record.pending == 0
    assert record.view_distance_m[40, 45] == pytest.approx(0.5)  # the wall, from either side
    assert record.view_distance_m[40, 43] == pytest.approx(0.3)  # from (40, 40), facing it
    assert record.view_distance_m[40, 47] == pytest.approx(0.3)  # from (40, 50), facing it
    assert np.isinf(record.view_distance_m[40, 60])  # 2 m east of the first pose, behind the wall
    assert record.visited_cells.tolist() == [[40, 40], [40, 50]]
    record.visit((3, 4))
    assert record.visited_cells.tolist() == [[40, 40], [40, 50], [3, 4]]


def test_a_moved_record_keeps_every_cell_in_place() -> None:
    record = ViewRecord((81, 81), 0.1)
    record.add((40, 40), EAST)
    record.update(free_map())
    moved = record.moved((5, -2), (90, 90))
    assert moved.view_distance_m.shape == (90, 90)
    assert moved.view_distance_m[45, 58] == pytest.approx(2.0)  # (40, 60) of the old grid
    assert moved.visited_cells.tolist() == [[45, 38]]
    assert np.isfinite(moved.view_distance_m).sum() == np.isfinite(record.view_distance_m).sum()


def test_the_derivation_never_misses_a_cell_the_sensor_saw() -> None:
    # Pillars in a room: every cell the simulator's sensor saw from a pose is derived as seen
    # from at most that pose's distance (unknown cells do not block the derived rays).
    rng = np.random.default_rng(3)
    truth = free_map(61)
    truth[rng.random(truth.shape) < 0.06] = OCCUPIED
    truth[30, 30] = FREE
    scene = Scene(Workspace("pillars", Grid.from_cells(truth)))
    internal = np.full(truth.shape, UNKNOWN, dtype=np.uint8)
    record = ViewRecord(truth.shape, 0.1)
    visible = []
    for k in range(9):
        yaw = 2 * math.pi * k / 9
        cells = scene.sensor.visible_cells((30, 30), yaw)
        internal[cells[:, 0], cells[:, 1]] = truth[cells[:, 0], cells[:, 1]]
        record.add((30, 30), yaw)
        visible.append(cells)
    record.update(internal)
    for cells in visible:
        d = np.hypot(cells[:, 0] - 30, cells[:, 1] - 30) * 0.1
        assert (record.view_distance_m[cells[:, 0], cells[:, 1]] <= d + 1e-12).all()
    assert np.isinf(record.view_distance_m[internal == UNKNOWN]).all()


def test_a_view_is_what_the_camera_sees_on_the_known_map() -> None:
    """On a fully known map a view records exactly the camera's cells (:meth:`FovSensor.sense` on
    the map's obstacles, the robot's own cell cleared), each at its distance, at every heading
    (across +-pi too), and one :class:`ViewRecord` update of many views is the views one by one."""
    rng = np.random.default_rng(3)
    cells = np.where(rng.random((61, 71)) < 0.06, OCCUPIED, FREE).astype(np.uint8)
    cells[20, 10:60] = OCCUPIED  # a long wall, seen at grazing incidence
    cells[5, 60] = OCCUPIED  # a robot standing on a known obstacle
    record = ViewRecord(cells.shape, 0.1)
    expected = np.full(cells.shape, np.inf)
    for cell in [(30, 30), (22, 15), (5, 60)]:
        clear = cells == OCCUPIED
        clear[cell] = False
        for yaw in np.linspace(-math.pi, math.pi, 17):
            want = FovSensor(clear, 0.1).visible_cells(cell, float(yaw))
            got = one_view(cells, cell, float(yaw))
            assert np.array_equal(np.argwhere(np.isfinite(got)), np.unique(want, axis=0)), (cell, yaw)
            d = np.hypot(want[:, 0] - cell[0], want[:, 1] - cell[1]) * 0.1
            assert np.array_equal(got[want[:, 0], want[:, 1]], d)
            record.add(cell, float(yaw))
            np.minimum(expected, got, out=expected)
    record.update(cells)
    assert np.array_equal(record.view_distance_m, expected)


def test_views_take_the_robots_camera_whatever_sensor_it_is() -> None:
    record = ViewRecord((81, 81), 0.1, RobotModel(fov=LidarConfig(range_m=2.0)))
    record.add((40, 40), EAST)
    record.update(free_map())
    seen = record.view_distance_m
    assert seen[40, 30] == pytest.approx(1.0) and seen[60, 40] == pytest.approx(2.0)  # behind, and 90 degrees off
    assert np.isinf(seen[40, 61]) and np.isinf(seen[61, 40])  # 2.1 m: beyond its range
    assert seen[40, 40] == 0.0


def test_a_known_wall_at_grazing_incidence_is_recorded_and_hides_what_lies_behind_it() -> None:
    cells = free_map()
    cells[45, :] = OCCUPIED  # 0.5 m to the left of the heading: in the sector from column 54 to 71
    cells[48:51, 50:70] = OCCUPIED  # a known box behind it
    seen = one_view(cells, (40, 40))
    assert np.isfinite(seen[45, 54:72]).all() and np.isinf(seen[45, 53]) and np.isinf(seen[45, 72])
    assert seen[45, 54] == pytest.approx(math.hypot(5, 14) * 0.1)
    assert np.isinf(seen[46:]).all()
