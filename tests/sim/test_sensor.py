"""The 3.2 m / 40 degree field of view with line of sight (SPEC §3, paper)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from alcon.sim.sensing import Sensor
from alcon.sim.sensor import FovConfig, FovSensor
from alcon.world.grid import GridFrame

RES = 0.1
SECTOR_M2 = math.pi * 3.2**2 * 40 / 360  # 3.5744 m²
CENTRE = (50, 50)


def empty_sensor(size: int = 101) -> FovSensor:
    return FovSensor(np.zeros((size, size), dtype=bool), RES)


def as_set(cells: np.ndarray) -> set[tuple[int, int]]:
    return {(int(r), int(c)) for r, c in cells}


def test_sector_area_matches_the_formula() -> None:
    assert SECTOR_M2 == pytest.approx(3.574434, abs=1e-6)


@pytest.mark.parametrize(
    "yaw",
    [0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4, math.pi, -3 * math.pi / 4, -math.pi / 2, -math.pi / 4, 0.3, 1.0, 2.5, -1.2],
)
def test_footprint_on_an_empty_grid_is_the_sector_area(yaw: float) -> None:
    """Within 1.5% at these headings (cell counting at a few others is up to 4% off, see below)."""
    cells = empty_sensor().visible_cells(CENTRE, yaw)
    area = len(cells) * RES**2
    assert area == pytest.approx(SECTOR_M2, rel=0.015)
    assert len(np.unique(cells, axis=0)) == len(cells), "no duplicate cells"
    assert CENTRE in as_set(cells)


def test_footprint_averaged_over_headings_is_the_sector_area() -> None:
    sensor = empty_sensor()
    counts = [len(sensor.visible_cells(CENTRE, 2 * math.pi * k / 72)) for k in range(72)]
    assert np.mean(counts) * RES**2 == pytest.approx(SECTOR_M2, rel=0.015)
    # Lattice noise only: every heading stays within 5%.
    assert min(counts) * RES**2 > 0.95 * SECTOR_M2 and max(counts) * RES**2 < 1.05 * SECTOR_M2


@pytest.mark.parametrize("yaw", [0.0, math.pi / 4, 2.0, -math.pi / 2])
def test_visible_cells_lie_in_the_sector(yaw: float) -> None:
    cells = empty_sensor().visible_cells(CENTRE, yaw)
    d = cells - np.array(CENTRE)
    dist_m = np.hypot(d[:, 0], d[:, 1]) * RES
    assert dist_m.max() <= 3.2 + 1e-9, "nothing beyond 3.2 m"
    away = (d != 0).any(axis=1)
    # Rows are +y and columns +x, so the bearing of an offset is atan2(drow, dcol).
    bearing = np.arctan2(d[away, 0], d[away, 1])
    off = np.abs((bearing - yaw + math.pi) % (2 * math.pi) - math.pi)
    assert off.max() <= math.radians(20) + 1e-9


def test_heading_zero_faces_plus_x_and_half_pi_faces_plus_y() -> None:
    sensor = empty_sensor()
    east = as_set(sensor.visible_cells(CENTRE, 0.0))
    north = as_set(sensor.visible_cells(CENTRE, math.pi / 2))
    assert (50, 82) in east and (50, 18) not in east  # 3.2 m along +x (column + 32)
    assert (82, 50) in north and (18, 50) not in north  # 3.2 m along +y (row + 32)
    assert (50, 83) not in east  # 3.3 m: out of range


def sector_cells(centre: tuple[int, int], yaw: float, range_cells: int = 32, fov_deg: float = 40.0) -> set[tuple[int, int]]:
    """Cell centres inside the sector, by brute force: the robot's cell plus every offset within range and angle."""
    want = {centre}
    for dr in range(-range_cells, range_cells + 1):
        for dc in range(-range_cells, range_cells + 1):
            bearing_off = abs((math.atan2(dr, dc) - yaw + math.pi) % (2 * math.pi) - math.pi)
            if (dr or dc) and math.hypot(dr, dc) <= range_cells + 1e-9 and bearing_off <= math.radians(fov_deg / 2) + 1e-9:
                want.add((centre[0] + dr, centre[1] + dc))
    return want


@pytest.mark.parametrize("yaw", [0.0, 2.0, -math.pi / 4])
def test_every_cell_of_the_sector_is_seen_on_an_empty_grid(yaw: float) -> None:
    got = as_set(empty_sensor().visible_cells(CENTRE, yaw))
    assert got == sector_cells(CENTRE, yaw)


def test_an_occupied_cell_is_seen_and_casts_a_shadow() -> None:
    opaque = np.zeros((101, 101), dtype=bool)
    opaque[50, 60] = True  # 1 m ahead on the heading
    seen = as_set(FovSensor(opaque, RES).visible_cells(CENTRE, 0.0))
    assert (50, 60) in seen, "the obstacle itself is visible"
    assert (50, 59) in seen
    for col in range(61, 83):
        assert (50, col) not in seen, f"(50, {col}) lies straight behind the obstacle"
    # Far off the shadow's axis: still visible.
    assert (56, 80) in seen and (44, 80) in seen
    # The shadow widens with distance: 1.1 m away it is one cell wide, 2.0 m away three.
    assert (49, 61) in seen and (51, 61) in seen
    assert (49, 70) not in seen and (51, 70) not in seen


def test_cells_outside_the_map_are_never_returned() -> None:
    sensor = FovSensor(np.zeros((20, 20), dtype=bool), RES)
    cells = sensor.visible_cells((10, 10), 0.0)
    assert cells[:, 0].min() >= 0 and cells[:, 1].max() <= 19
    # Columns 11..19 along row 10 are visible, the map edge ends the view.
    assert {(10, c) for c in range(10, 20)} <= as_set(cells)


def test_line_of_sight_agrees_with_visible_cells() -> None:
    rng = np.random.default_rng(7)
    opaque = rng.random((61, 61)) < 0.08
    opaque[30, 30] = False
    sensor = FovSensor(opaque, RES)
    for yaw in (0.0, 1.0, math.pi / 4, -2.5):
        seen = as_set(sensor.visible_cells((30, 30), yaw))
        # Every cell of the sector (ignoring occlusion), asked with line_of_sight.
        sector = as_set(FovSensor(np.zeros_like(opaque), RES).visible_cells((30, 30), yaw)) - {(30, 30)}
        to = np.array(sorted(sector))
        los = sensor.line_of_sight(np.tile([30, 30], (len(to), 1)), to)
        assert {tuple(c) for c, v in zip(to.tolist(), los, strict=True) if v} == seen - {(30, 30)}
        assert 0 < los.sum() < len(to)  # the random obstacles hide some cells, not all


def test_line_of_sight_ignores_heading_but_not_range() -> None:
    sensor = empty_sensor()
    frm = np.array([[50, 50]] * 4)
    to = np.array([[50, 18], [82, 50], [50, 83], [73, 73]])  # behind, aside, 3.3 m, 3.25 m
    assert sensor.line_of_sight(frm, to).tolist() == [True, True, False, False]


def test_a_wall_hides_the_room_behind_it() -> None:
    opaque = np.zeros((101, 101), dtype=bool)
    opaque[:, 55] = True
    cells = FovSensor(opaque, RES).visible_cells(CENTRE, 0.0)
    assert cells[:, 1].max() == 55
    assert (50, 55) in as_set(cells)


def test_a_wall_at_grazing_incidence_is_seen_and_hides_what_lies_behind_it(rays_clear: Callable[..., tuple[bool, bool, bool]]) -> None:
    opaque = np.zeros((101, 101), dtype=bool)
    opaque[55, :] = True  # a wall 0.5 m to the robot's left, along its heading
    opaque[58:61, 60:90] = True  # a box behind the wall
    sensor = FovSensor(opaque, RES)
    seen = as_set(sensor.visible_cells(CENTRE, 0.0))
    # Row 55 lies in the sector from column 64 (19.7° off the heading; column 63 is 21.0° off) to
    # column 81 (3.14 m away), all of it under 20° of incidence. The ray to the centre of (55, 64)
    # crosses row 54.5 at column 62.6, in the wall cell (55, 63); the ray to the middle of its
    # near side, (54.5, 64), stays in rows 50..54.
    assert {(55, c) for c in range(64, 82)} <= seen
    assert (55, 63) not in seen and (55, 82) not in seen
    assert max(r for r, _ in seen) == 55, "nothing behind the wall, opaque or free"
    assert rays_clear(opaque, CENTRE, (5, 14)) == (False, True, False)  # centre, side across the row, across the column


def test_a_free_cell_is_still_seen_only_through_its_centre() -> None:
    """The sides count for opaque cells alone: free cells are seen exactly as before."""
    opaque = np.zeros((101, 101), dtype=bool)
    opaque[55, 51:] = True  # the wall of the test above from column 51, but for a gap at (55, 64)
    opaque[55, 64] = False
    seen = as_set(FovSensor(opaque, RES).visible_cells(CENTRE, 0.0))
    assert (55, 64) not in seen  # its centre ray crosses (55, 63); the ray to its side would not
    opaque[55, 64] = True
    assert (55, 64) in as_set(FovSensor(opaque, RES).visible_cells(CENTRE, 0.0))


def test_an_opaque_cell_behind_a_corner_touching_pair_is_not_seen() -> None:
    rows, cols = np.mgrid[0:60, 0:60]
    opaque = (rows + cols == 41) | (rows + cols == 42)  # a two-cell thick anti-diagonal wall
    seen = as_set(FovSensor(opaque, RES).visible_cells((10, 10), math.pi / 4))
    first = {c for c in sector_cells((10, 10), math.pi / 4) if sum(c) == 41}
    assert len(first) == 8 and first <= seen
    # A cell of the second layer could be seen only through its sides facing the robot, its
    # lower and its left one, and both border the first layer.
    assert max(r + c for r, c in seen) == 41


def test_range_and_angle_are_configurable() -> None:
    sensor = FovSensor(np.zeros((61, 61), dtype=bool), RES, FovConfig(range_m=2.0, fov_deg=90.0))
    cells = sensor.visible_cells((30, 30), 0.3)
    assert as_set(cells) == sector_cells((30, 30), 0.3, range_cells=20, fov_deg=90.0)
    assert len(cells) * RES**2 == pytest.approx(math.pi * 2.0**2 / 4, rel=0.015)


def test_a_diagonal_wall_blocks_sight() -> None:
    rows, cols = np.mgrid[0:60, 0:60]
    opaque = (rows + cols) == 41  # an anti-diagonal wall, 8-connected
    sensor = FovSensor(opaque, RES)
    seen = sensor.visible_cells((10, 10), math.pi / 4)
    beyond = seen[(seen[:, 0] + seen[:, 1]) > 41]
    assert len(beyond) == 0, f"{len(beyond)} cells seen through the wall, e.g. {beyond[:3].tolist()}"
    # A second wall behind it, its sides facing the robot free: the rays to them slip through too.
    far = FovSensor(opaque | ((rows + cols) == 46), RES).visible_cells((10, 10), math.pi / 4)
    assert as_set(far) == as_set(seen)


def test_sees_any_agrees_with_visible_cells() -> None:
    rng = np.random.default_rng(11)
    opaque = rng.random((61, 61)) < 0.08
    opaque[30, 30] = False
    sensor = FovSensor(opaque, RES)
    for yaw in (0.0, 1.0, -2.5):
        seen = as_set(sensor.visible_cells((30, 30), yaw))
        for cell in [(30, 30), (30, 45), (44, 38), (30, 15), (5, 5), (30, 80)]:
            assert sensor.sees_any((30, 30), yaw, np.array([cell])) is (cell in seen), (yaw, cell)
    assert sensor.sees_any((30, 30), 0.0, np.zeros((0, 2), np.int64)) is False
    # The interface's own answer, from the cells seen, is the sensor's fast one.
    for yaw in (0.0, 1.0, -2.5):
        for cell in [(30, 30), (30, 45), (44, 38), (30, 15), (5, 5), (30, 80), (-3, 30)]:
            assert Sensor.sees_any(sensor, (30, 30), yaw, np.array([cell])) is sensor.sees_any((30, 30), yaw, np.array([cell]))


def test_the_camera_is_a_sensor_whose_hits_are_the_opaque_cells_it_sees() -> None:
    opaque = np.zeros((101, 101), dtype=bool)
    opaque[40:61, 55] = True  # a wall 0.5 m ahead, 2 m long
    camera = FovConfig().on_grid(opaque, GridFrame(opaque.shape, RES))
    assert isinstance(camera, FovSensor) and isinstance(camera, Sensor)
    assert (camera.range_m, camera.fov_deg, camera.resolution_m) == (3.2, 40.0, RES)
    assert camera.nbytes == (101 + 2 * 33) ** 2  # the opacity padded by the reach, 33 cells a side
    sight = camera.sense(CENTRE, 0.0)
    assert np.array_equal(sight.cells, camera.visible_cells(CENTRE, 0.0)) and sight.cells[0].tolist() == [50, 50]
    assert sight.hit.sum() == 3 and not sight.hit[0]
    # The wall's cells within the 40 degree sector: rows 50 +- 5 * tan(20 degrees), i.e. 49..51.
    assert as_set(sight.hit_cells) == {(49, 55), (50, 55), (51, 55)}


def test_rays_built_in_chunks_are_the_rays_built_at_once(monkeypatch: pytest.MonkeyPatch) -> None:
    from alcon.sim import sensor as sensor_module

    whole = sensor_module.FovRays(0.1)
    monkeypatch.setattr(sensor_module, "RAY_CHUNK", 97)
    chunked = sensor_module.FovRays(0.1)
    assert whole.offsets.shape == (3208, 2)  # the 3209 lattice points within 32 cells, less the robot cell
    for table, parts in ((whole.centre, chunked.centre), (whole.sides, chunked.sides)):
        for name in ("samples", "sides_a", "sides_b", "sample_counts", "slip_counts"):
            assert np.array_equal(getattr(table, name), getattr(parts, name))
    assert sensor_module.fov_rays(0.1) is sensor_module.fov_rays(0.1)  # built once per process


def _unseen_by_tables(rays, padded: np.ndarray, idx: np.ndarray, base: np.ndarray) -> np.ndarray:
    """The rule in plain numpy on the ray tables: the centre ray is blocked and, for an opaque
    end cell, no side ray whose far cell is clear reaches it."""
    flat = padded.ravel()
    width = padded.shape[1]
    unseen = rays.centre.obstructed(padded, idx, base)
    ends = rays.offsets[idx, 0] * width + rays.offsets[idx, 1]
    for side in (idx, idx + len(rays.offsets)):
        across = rays.across[side, 0] * width + rays.across[side, 1]
        clear = ~flat[across + base] & ~rays.sides.obstructed(padded, side, base)
        unseen &= ~(flat[ends + base] & clear)
    return unseen


def test_the_compiled_test_is_the_table_rule_and_the_sector_is_in_sector() -> None:
    """``FovRays.unseen`` and ``retry_sides`` (compiled) against the same rule on the ray tables in
    numpy, on random opacity from one pose and from many, and ``sector`` against ``in_sector``."""
    from alcon.sim.sensor import fov_rays, pad_opacity

    rays = fov_rays(0.1)
    rng = np.random.default_rng(4)
    mixed = by_side = 0  # poses that see some but not all cells; cells seen only through a side
    for _ in range(30):
        padded = pad_opacity(rng.random((40, 50)) < rng.uniform(0.02, 0.4), rays.pad)
        rows = rng.integers(0, 40, 64) + rays.pad
        cols = rng.integers(0, 50, 64) + rays.pad
        idx = rng.integers(0, len(rays.offsets), 64)
        base = rows * padded.shape[1] + cols
        want = _unseen_by_tables(rays, padded, idx, base)
        assert np.array_equal(rays.unseen(padded, idx, rows, cols), want)
        assert np.array_equal(rays.retry_sides(padded, idx, base, rays.centre.obstructed(padded, idx, base)), want)
        every = np.arange(len(rays.offsets))
        one = np.full(len(every), base[0])
        want = _unseen_by_tables(rays, padded, every, one)
        assert np.array_equal(rays.unseen(padded, every, int(rows[0]), int(cols[0])), want)
        assert np.array_equal(rays.retry_sides(padded, every, int(base[0]), rays.centre.obstructed(padded, every, int(base[0]))), want)
        mixed += bool(want.any() and not want.all())
        by_side += int((rays.centre.obstructed(padded, every, int(base[0])) & ~want).sum())
    assert mixed >= 20 and by_side > 0
    for yaw in np.linspace(-2 * math.pi, 2 * math.pi, 721):
        assert np.array_equal(rays.sector(float(yaw)), np.flatnonzero(rays.in_sector(float(yaw))))
