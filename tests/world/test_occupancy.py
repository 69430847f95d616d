"""Occupancy maps read and checked once, in any of their shapes (SPEC §13, §14).

The hand-made map is 3 x 4 cells of 0.5 m with its origin at (-1.0, 2.0) m: row 0 (min y) is
``100, 100, 0, -1``, row 1 ``0, 50, 20, 19``, row 2 ``65, 64, 101, -128``.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, GridFrame
from alcon.world.map_io import RosMap
from alcon.world.occupancy import OccupancyMap, float32_decimal, read_occupancy

DATA = np.array([[100, 100, 0, -1], [0, 50, 20, 19], [65, 64, 101, -128]], dtype=np.int8)
F, X, U = FREE, OCCUPIED, UNKNOWN  # X: occupied


def message(data: Any = None, resolution: float = 0.5, width: int = 4, height: int = 3,
            x: float = -1.0, y: float = 2.0, q: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)) -> SimpleNamespace:
    """A stand-in with the fields of ``nav_msgs/OccupancyGrid``."""
    data = np.array([[100, 100, 0, -1], [0, 50, 20, 19], [65, 64, 100, -1]], np.int8).ravel().tolist() if data is None else data
    orientation = SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3])
    origin = SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=0.0), orientation=orientation)
    return SimpleNamespace(data=data, info=SimpleNamespace(resolution=resolution, width=width, height=height, origin=origin))


def test_a_float32_resolution_is_read_as_its_decimal() -> None:
    wire = float(np.float32(0.1))  # nav_msgs/OccupancyGrid.info.resolution is a float32
    assert wire != 0.1 and float32_decimal(wire) == 0.1 and float32_decimal(0.05) == 0.05
    assert read_occupancy(message(resolution=wire)).frame.resolution_m == 0.1


def test_the_three_shapes_give_one_map() -> None:
    expected = GridFrame((3, 4), 0.5, (-1.0, 2.0))
    fields = SimpleNamespace(data=DATA.ravel().tolist(), width=4, height=3, resolution=0.5, origin=(-1.0, 2.0))
    for m in (RosMap(DATA, 0.5, (-1.0, 2.0, 0.0)), fields):
        o = read_occupancy(m)
        assert o.frame == expected and o.data.dtype == np.int8 and (o.data == DATA).all()
    msg = read_occupancy(message())
    assert msg.frame == expected and msg.data[2].tolist() == [65, 64, 100, -1]
    assert (msg.occupied_thresh, msg.free_thresh) == (0.65, 0.196)  # a message has none: the shared maps'


def test_cells_follow_map_savers_trinary_rule() -> None:
    # Thresholds 0.65 / 0.196: >= 65 occupied, <= 20 free (free wins), outside 0..100 unknown.
    o = read_occupancy(RosMap(DATA, 0.5, (-1.0, 2.0, 0.0)))
    assert o.cells().tolist() == [[X, X, F, U], [F, U, F, F], [X, U, U, U]]
    occupied, free = o.masks(((1, 3), (1, 3)))
    assert occupied.tolist() == [[False, False], [False, False]] and free.tolist() == [[False, True], [False, False]]
    assert o.cells(((2, 3), (0, 2))).tolist() == [[X, U]]
    # Thresholds of the map itself: occupied from 50, free up to 50 (free wins where both hold).
    own = read_occupancy(RosMap(DATA, 0.5, (-1.0, 2.0, 0.0), occupied_thresh=0.5, free_thresh=0.5))
    assert own.cells().tolist() == [[X, X, F, U], [F, F, F, F], [X, X, U, U]]


def test_contains_xy_takes_the_lower_and_left_edges() -> None:
    o = read_occupancy(RosMap(DATA, 0.5, (-1.0, 2.0, 0.0)))  # x -1.0..1.0, y 2.0..3.5 m
    assert o.contains_xy(-1.0, 2.0) and o.contains_xy(0.99, 3.49)
    assert not o.contains_xy(1.0, 2.5) and not o.contains_xy(0.0, 3.5) and not o.contains_xy(-1.01, 2.5)


def test_a_map_goes_back_to_a_rosmap_unchanged() -> None:
    m = RosMap(DATA, 0.5, (-1.0, 2.0, 0.0), occupied_thresh=0.7, free_thresh=0.1)
    back = read_occupancy(m).rosmap()
    assert (back.data == DATA).all() and back.origin == (-1.0, 2.0, 0.0) and back.resolution == 0.5
    assert (back.occupied_thresh, back.free_thresh) == (0.7, 0.1)
    assert isinstance(read_occupancy(message()), OccupancyMap)


def test_a_zero_quaternion_is_no_rotation_and_bytes_are_int8() -> None:
    o = read_occupancy(message(q=(0.0, 0.0, 0.0, 0.0)))
    assert o.frame.origin_xy == (-1.0, 2.0)
    raw = bytes(np.array([0, 100, -1, 0], np.int8).tobytes())  # uint8[] arrives as bytes
    o = read_occupancy(message(data=raw, width=2, height=2))
    assert o.data.tolist() == [[0, 100], [-1, 0]]


def bad_maps() -> list[tuple[str, Any, str]]:
    fields = dict(data=DATA, resolution=0.5, origin=(0.0, 0.0, 0.0))
    return [
        ("no fields", SimpleNamespace(data=DATA), "is not an occupancy grid"),
        ("resolution 0", SimpleNamespace(**{**fields, "resolution": 0.0}), "resolution must be > 0 m"),
        ("resolution NaN", message(resolution=math.nan), "resolution must be finite"),
        ("empty", RosMap(np.zeros((0, 3), np.int8), 0.1, (0.0, 0.0, 0.0)), r"is empty \(3 x 0 cells\)"),
        ("width 0", message(width=0), r"is empty \(0 x 3 cells\)"),
        ("short data", message(data=[0] * 11), "holds 11 cells, not width x height = 4 x 3 = 12"),
        ("flat, no size", SimpleNamespace(**{**fields, "data": [0] * 12}), "width and height are needed"),
        ("shape", SimpleNamespace(**fields, width=3, height=4), "4 x 3 cells, not width x height = 3 x 4"),
        ("3-D", SimpleNamespace(**{**fields, "data": np.zeros((2, 2, 2), np.int8)}), "2-D"),
        ("float data", SimpleNamespace(**{**fields, "data": DATA.astype(float)}), "integer occupancy"),
        ("beyond int8", SimpleNamespace(**{**fields, "data": DATA.astype(np.int16) * 2}), "must fit int8"),
        ("101 on the wire", message(data=[101] + [0] * 11), r"must be -1 \(unknown\) or 0..100, found 0..101"),
        ("origin inf", message(x=math.inf), "origin x must be finite"),
        ("rotated message", message(q=(0.0, 0.0, math.sin(0.15), math.cos(0.15))), r"origin is rotated \(by 17.2 deg\)"),
        ("rotated field", SimpleNamespace(**{**fields, "origin": (0.0, 0.0, 0.5)}), r"origin is rotated \(yaw 0.5 rad\)"),
        ("origin of 4", SimpleNamespace(**{**fields, "origin": (0.0, 0.0, 0.0, 0.0)}), "origin must be"),
    ]


@pytest.mark.parametrize(("case", "m", "says"), bad_maps(), ids=[c[0] for c in bad_maps()])
def test_a_bad_map_is_refused_in_one_line_naming_it(case: str, m: Any, says: str) -> None:
    with pytest.raises(AlconError, match=says) as err:
        read_occupancy(m, "internal map")
    assert str(err.value).startswith("the internal map") and "\n" not in str(err.value)
