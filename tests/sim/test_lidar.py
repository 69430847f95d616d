"""The 360 degree lidar of the mapped prior: ranges, cells crossed, line of sight (SPEC §4.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.sim import lidar as lidar_module
from alcon.sim.lidar import Lidar, LidarConfig
from alcon.sim.sensing import Sensor
from alcon.world.grid import GridFrame

RES = 0.1
ROOM_CENTRE_XY = (2.1, 1.6)


def room() -> Lidar:
    """A closed 4 m x 3 m room: 40 x 30 free cells (x 0.1..4.1 m, y 0.1..3.1 m) in one-cell walls."""
    opaque = np.zeros((32, 42), dtype=bool)
    opaque[0, :] = opaque[-1, :] = opaque[:, 0] = opaque[:, -1] = True
    return Lidar(opaque, GridFrame(opaque.shape, RES))


def open_floor(*cells: tuple[int, int], size: int = 61, range_m: float = 10.0) -> Lidar:
    """A ``size`` x ``size`` grid, free but for ``cells``."""
    opaque = np.zeros((size, size), dtype=bool)
    for r, c in cells:
        opaque[r, c] = True
    return Lidar(opaque, GridFrame(opaque.shape, RES), LidarConfig(range_m=range_m))


def beam(deg: float) -> int:
    return int(round(deg / 0.5))


def ranges_from_cell(lidar: Lidar, cell: tuple[int, int], yaw: float = 0.0) -> np.ndarray:
    """One scan from the centre of ``cell`` (origin at 0, 0)."""
    x, y = (cell[1] + 0.5) * RES, (cell[0] + 0.5) * RES
    scan = lidar.scan([[x, y, yaw]])
    assert scan.range_m.shape == scan.hit.shape == (1, 720)
    return np.where(scan.hit[0], scan.range_m[0], np.nan)


def test_the_default_lidar_is_the_specs() -> None:
    config = LidarConfig()
    assert (config.range_m, config.fov_deg, config.n_beams) == (10.0, 360.0, 720)
    angles = config.beam_angles_rad()
    assert angles[0] == 0.0 and angles[1] == pytest.approx(math.radians(0.5)) and angles[-1] == pytest.approx(math.radians(359.5))
    assert isinstance(config.on_grid(np.zeros((3, 3), dtype=bool), GridFrame((3, 3))), Sensor)


@pytest.mark.parametrize("bad", [dict(range_m=0.0), dict(range_m=math.inf), dict(beam_step_deg=0.7), dict(beam_step_deg=-0.5)])
def test_a_bad_lidar_is_refused(bad: dict[str, float]) -> None:
    with pytest.raises(AlconError):
        LidarConfig(**bad)


def test_ranges_in_a_closed_room_along_the_axes_and_diagonals() -> None:
    scan = room().scan([[*ROOM_CENTRE_XY, 0.0]])
    r = scan.range_m[0]
    assert scan.hit.all()  # a closed room: every beam hits a wall
    assert [r[beam(a)] for a in (0, 90, 180, 270)] == pytest.approx([2.0, 1.5, 2.0, 1.5], abs=1e-9)
    # 45 degrees: the beams rise 1.5 m to the long walls before they cross the 2 m to the short ones.
    assert [r[beam(a)] for a in (45, 135, 225, 315)] == pytest.approx([1.5 * math.sqrt(2)] * 4, abs=1e-9)
    # The room's corner lies at atan(1.5 / 2) = 36.87 degrees: 36.5 meets the short wall, 37 the long one.
    assert r[beam(36.5)] == pytest.approx(2.0 / math.cos(math.radians(36.5)), abs=1e-9)
    assert r[beam(37.0)] == pytest.approx(1.5 / math.sin(math.radians(37.0)), abs=1e-9)


def test_beams_turn_with_the_heading_and_scans_come_in_batches() -> None:
    poses = [[*ROOM_CENTRE_XY, math.pi / 2], [1.1, 1.1, 0.0]]  # the second 1 m from the west and south walls
    r = room().scan(poses).range_m
    assert r.shape == (2, 720)
    assert [r[0, beam(a)] for a in (0, 90, 180, 270)] == pytest.approx([1.5, 2.0, 1.5, 2.0], abs=1e-9)
    assert [r[1, beam(a)] for a in (0, 90, 180, 270)] == pytest.approx([3.0, 2.0, 1.0, 1.0], abs=1e-9)


def test_a_beam_through_a_corner_touches_the_cells_beside_it() -> None:
    # From the centre of (30, 30), the 45 degree beam passes exactly through the corner (32, 32)
    # after 1.5 * sqrt(2) cells: a cell beside that corner, either one, stops it.
    for pillar in [(32, 31), (31, 32)]:
        r = ranges_from_cell(open_floor(pillar), (30, 30))
        assert r[beam(45)] == pytest.approx(0.15 * math.sqrt(2), abs=1e-9), pillar
    r = ranges_from_cell(open_floor((32, 31)), (30, 30))
    # 45.5 degrees runs left of the corner, into the pillar's face at row 32; 44.5 passes it by.
    assert r[beam(45.5)] == pytest.approx(0.15 / math.sin(math.radians(45.5)), abs=1e-9)
    assert np.isnan(r[beam(44.5)])


def test_a_beam_that_clips_a_corner_by_a_fifth_of_a_millimetre_is_stopped() -> None:
    # The pillar (32, 33) has its corner at 1.5 rows and 2.5 columns from the robot, at 30.96 degrees;
    # the 31 degree beam crosses row 32 at column 32.996, then enters the pillar through its side.
    r = ranges_from_cell(open_floor((32, 33)), (30, 30))
    assert r[beam(31)] == pytest.approx(0.25 / math.cos(math.radians(31)), abs=1e-9)


def test_no_beam_slips_through_a_diagonal_wall() -> None:
    wall = [(r, 69 - r) for r in range(25, 45)]  # corner-touching cells across the 45 degree beam
    r = ranges_from_cell(open_floor(*wall), (30, 30))
    assert r[beam(45)] == pytest.approx(0.45 * math.sqrt(2), abs=1e-9)


def test_nothing_is_hit_beyond_the_range_or_beyond_the_grid() -> None:
    near = ranges_from_cell(open_floor(*[(r, 60) for r in range(61)], range_m=2.95), (30, 30))
    assert near[beam(0)] == pytest.approx(2.95, abs=1e-9)  # the wall's face at exactly the range: a hit
    lidar = open_floor(*[(r, 60) for r in range(61)], range_m=2.9)
    scan = lidar.scan([[3.05, 3.05, 0.0]])
    assert not scan.hit[0, beam(0)] and scan.range_m[0, beam(0)] == 2.9
    # Westward the grid ends 3.05 m away, within the range: outside the grid nothing blocks.
    far = open_floor(*[(r, 60) for r in range(61)]).scan([[3.05, 3.05, 0.0]])
    assert far.hit[0, beam(0)] and not far.hit[0, beam(180)] and far.range_m[0, beam(180)] == 10.0


def test_a_pose_off_the_grid_is_refused() -> None:
    with pytest.raises(ValueError, match="off the lidar's grid"):
        room().scan([[5.0, 1.0, 0.0]])


def test_the_room_is_seen_whole_and_its_walls_are_what_the_beams_hit() -> None:
    lidar = room()
    sight = lidar.sense((16, 21), 0.3)
    assert sight.cells[0].tolist() == [16, 21] and not sight.hit[0]
    cells = {(int(r), int(c)) for r, c in sight.cells}
    assert len(cells) == len(sight.cells)  # each once
    interior = {(r, c) for r in range(1, 31) for c in range(1, 41)}
    ring = {(r, c) for r in range(32) for c in range(42)} - interior
    corners = {(0, 0), (0, 41), (31, 0), (31, 41)}  # behind two walls: no beam reaches them
    assert cells == interior | (ring - corners)
    assert {(int(r), int(c)) for r, c in sight.hit_cells} == ring - corners


def test_line_of_sight_stops_at_the_first_opaque_cell_within_the_range() -> None:
    lidar = open_floor((30, 33), range_m=1.0)
    frm = np.tile([30, 30], (5, 1))
    to = np.array([[30, 33], [30, 35], [30, 30], [37, 30], [30, 20]])
    # the pillar itself; behind it; the own cell; 0.7 m north; 1 m west: exactly the range
    assert lidar.line_of_sight(frm, to).tolist() == [True, False, True, True, True]
    assert lidar.line_of_sight(np.array([[30, 30]]), np.array([[30, 19]])).tolist() == [False]  # 1.1 m
    assert lidar.sees_any((30, 30), 0.0, np.array([[30, 34], [30, 33]])) is True
    assert lidar.sees_any((30, 30), 0.0, np.array([[30, 34], [-1, 0]])) is False


def test_the_scans_leaps_through_free_space_land_where_the_march_would() -> None:
    """The batched scan leaps through free squares; the same beams marched cell by cell give the
    same hits and ranges, on random floors and ranges."""
    rng = np.random.default_rng(1)
    no_leaps = np.empty((0, 0), dtype=np.uint8)
    leapt = 0
    for _ in range(20):
        opaque = rng.random((120, 150)) < rng.uniform(0.002, 0.2)
        frame = GridFrame(opaque.shape, RES, (3.0, -2.0))
        lidar = Lidar(opaque, frame, LidarConfig(range_m=float(rng.uniform(1.0, 12.0))))
        poses = np.column_stack([rng.uniform(3.0, 18.0, 40), rng.uniform(-2.0, 10.0, 40), rng.uniform(-4.0, 4.0, 40)])
        scan = lidar.scan(poses)
        at = frame.world_to_float_cell(poses[:, :2]) + 0.5
        length, hit = lidar_module._scan(opaque, no_leaps, at[:, 0].copy(), at[:, 1].copy(), poses[:, 2].copy(),
                                         lidar.config.beam_angles_rad(), lidar.config.range_m / RES)
        assert np.array_equal(scan.hit, hit)
        assert np.allclose(scan.range_m, np.where(hit, length * RES, lidar.config.range_m), rtol=0, atol=1e-9)
        leapt += int((lidar_module._chessboard_clearance(opaque) >= lidar_module.LEAP_MIN_CELLS).sum())
    assert leapt > 0
