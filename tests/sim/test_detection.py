"""Object and room detection (SPEC §3): only visible things, probability falling with distance/size."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alcon.sim.detection import DetectionConfig, Detector
from alcon.sim.robot import RobotModel
from alcon.sim.sensor import FovConfig
from alcon.world.grid import FREE, Grid
from alcon.world.workspace import Room, Workspace, WorldObject

ROBOT = RobotModel()
SURE = RobotModel(detection=DetectionConfig(p_max=1.0, falloff_m=1e-3))
"""Detection certain inside the range, impossible outside: no luck involved."""


def workspace() -> Workspace:
    """10 x 30 cells, all free. Room 1 = cols 0..9 (100 cells), room 2 = cols 10..19 ("unknown"),
    room 3 = cols 20..29 rows 0..3 (40 cells); the rest has no room."""
    cells = np.full((10, 30), FREE, dtype=np.uint8)
    room_ids = np.zeros((10, 30), dtype=np.int32)
    room_ids[:, 0:10] = 1
    room_ids[:, 10:20] = 2
    room_ids[0:4, 20:30] = 3
    objects = (
        WorldObject(0, "sofa", (1.5, 0.5), (0.4, 0.3), room=2, solid=False),  # diagonal 0.5 m: range 1.5 m
        WorldObject(1, "bed", (1.5, 0.5), (2.0, 1.0), room=2, solid=False),  # diagonal 2.24 m: range 3.2 m
        WorldObject(2, "cup", (1.85, 0.85), (0.1, 0.1), room=2, solid=False),  # diagonal 0.14 m: range 0.8 m
    )
    rooms = (Room(1, "kitchen"), Room(2, "unknown"), Room(3, "bathroom"))
    return Workspace("hand", Grid.from_cells(cells), rooms, room_ids, objects)


def test_detection_range_scales_with_size_and_is_clipped() -> None:
    det = Detector(workspace(), ROBOT)
    ids = np.array([0, 1, 2])
    # p = 0.95 / (1 + exp((d - range) / 0.3)); at d = range it is 0.475.
    at_range = det.detection_probability(ids, np.array([1.5, 3.2, 0.8]))
    assert at_range == pytest.approx([0.475, 0.475, 0.475])
    p0 = det.detection_probability(np.array([0]), np.array([0.0]))[0]
    assert p0 == pytest.approx(0.95 / (1 + math.exp(-5.0)))  # 0.94364
    far = det.detection_probability(np.array([0, 1]), np.array([3.0, 3.0]))
    assert far[0] == pytest.approx(0.95 / (1 + math.exp(5.0)))  # small box 3 m away: 0.0064
    assert far[1] == pytest.approx(0.95 / (1 + math.exp(-0.2 / 0.3)))  # large box 3 m away: 0.63
    # Larger objects are detected from farther away.
    assert far[1] > far[0]


def test_the_detection_range_is_capped_by_the_robots_fov_range() -> None:
    # The bed's own range, 3 x 2.24 m, exceeds any sensor: the FOV range caps it. With a 2 m FOV,
    # p(2 m) = 0.475 and p(1.7 m) = 0.95 / (1 + e^-1) = 0.69451; with the default 3.2 m FOV,
    # p(2 m) = 0.95 / (1 + e^-4) = 0.93291.
    short = Detector(workspace(), RobotModel(fov=FovConfig(range_m=2.0), recognition_radius_m=1.6))
    assert short.detection_probability(np.array([1, 1]), np.array([2.0, 1.7])) == pytest.approx([0.475, 0.69451], abs=1e-5)
    assert Detector(workspace(), ROBOT).detection_probability(np.array([1]), np.array([2.0]))[0] == pytest.approx(0.93291, abs=1e-5)
    # The factor stretches the range only up to the cap: a sofa (range 1.5 m) with factor 2 reaches 2 m, not 3 m.
    stretched = short.detection_probability(np.array([0]), np.array([2.0]), factor=np.array([2.0]))
    assert stretched[0] == pytest.approx(0.475)


def test_an_object_is_detected_only_when_one_of_its_cells_is_visible() -> None:
    ws = workspace()
    det = Detector(ws, SURE)
    rng = np.random.default_rng(0)
    sofa_cells = ws.object_cells(ws.objects[0])
    robot = np.array([1.5, 0.2])  # 0.15 m from the sofa's box
    det.update(np.array([[0, 0], [9, 29]]), robot, decision=0, rng=rng)
    assert det.objects == {}
    det.update(sofa_cells[:1], robot, decision=3, rng=rng)
    # The sofa's cells are also the bed's (the later object owns them in the id map): the bed is seen.
    assert set(det.objects) == {1}
    d = det.objects[1]
    assert (d.label, d.kind, d.source_id, d.first_seen) == ("bed", "object", 1, 3)
    assert d.center_xy == (1.5, 0.5) and d.size_xy == (2.0, 1.0)


def test_distance_decides_between_small_and_large_objects() -> None:
    ws = workspace()
    cup = ws.objects[2]
    cup_cells = ws.object_cells(cup)
    assert cup_cells.tolist() == [[8, 18]]
    near = Detector(ws, SURE)
    near.update(cup_cells, np.array([1.85, 0.25]), 0, np.random.default_rng(0))  # 0.55 m < 0.8 m
    assert 2 in near.objects
    far = Detector(ws, SURE)
    far.update(cup_cells, np.array([0.75, 0.85]), 0, np.random.default_rng(0))  # 1.05 m > 0.8 m
    assert 2 not in far.objects


def test_missed_detections_follow_p_max() -> None:
    ws = workspace()
    cells = ws.object_cells(ws.objects[2])
    hits = 0
    n = 600
    for seed in range(n):
        det = Detector(ws, ROBOT)
        det.update(cells, np.array([1.85, 0.85]), 0, np.random.default_rng(seed))  # inside the box: p = 0.9436
        hits += 2 in det.objects
    p = 0.95 / (1 + math.exp(-0.8 / 0.3))
    assert abs(hits / n - p) < 4 * math.sqrt(p * (1 - p) / n)


def test_detections_are_kept_with_their_first_decision() -> None:
    ws = workspace()
    det = Detector(ws, SURE)
    cells = ws.object_cells(ws.objects[2])
    det.update(cells, np.array([1.85, 0.75]), 1, np.random.default_rng(0))
    det.update(cells, np.array([1.85, 0.75]), 7, np.random.default_rng(0))
    det.update(np.array([[0, 0]]), np.array([0.0, 0.0]), 9, np.random.default_rng(0))
    assert det.objects[2].first_seen == 1
    assert [d.label for d in det.all] == ["cup"]


def room_cells(rows: range, cols: range) -> np.ndarray:
    return np.array([(r, c) for r in rows for c in cols])


def test_room_is_detected_at_the_centroid_of_what_was_seen_once_30_percent_is_seen() -> None:
    ws = workspace()
    det = Detector(ws, ROBOT)
    rng = np.random.default_rng(0)
    robot = np.array([0.5, 0.5])
    det.update(room_cells(range(0, 2), range(0, 10)), robot, 0, rng)  # 20 of 100 cells
    det.update(room_cells(range(2, 3), range(0, 9)), robot, 1, rng)  # 29 of 100
    assert 1 not in det.rooms
    det.update(np.array([[2, 9]]), robot, 2, rng)  # 30 of 100: rows 0..2
    cue = det.rooms[1]
    assert (cue.label, cue.kind, cue.source_id, cue.first_seen) == ("kitchen", "room", 1, 2)
    assert cue.center_xy == pytest.approx((0.5, 0.15))  # columns 0..9 -> x 0.05..0.95; rows 0..2 -> y 0.15
    assert cue.size_xy == pytest.approx((math.sqrt(30) * 0.1,) * 2)
    # More of the room moves the centroid but keeps the first decision; seen cells count once.
    det.update(room_cells(range(0, 6), range(0, 10)), robot, 5, rng)
    cue = det.rooms[1]
    assert cue.first_seen == 2
    assert cue.center_xy == pytest.approx((0.5, 0.3))  # rows 0..5 -> y mean 0.3
    assert cue.size_xy == pytest.approx((math.sqrt(60) * 0.1,) * 2)


def test_a_small_room_needs_the_minimum_cell_count_and_unknown_rooms_are_never_cues() -> None:
    ws = workspace()
    det = Detector(ws, ROBOT)
    rng = np.random.default_rng(0)
    # Room 3 has 40 cells: 30% is 12, but 20 cells are required.
    det.update(room_cells(range(0, 1), range(20, 30)) , np.zeros(2), 0, rng)
    det.update(room_cells(range(1, 2), range(20, 29)), np.zeros(2), 0, rng)  # 19 cells
    assert 3 not in det.rooms
    det.update(np.array([[1, 29]]), np.zeros(2), 1, rng)
    assert det.rooms[3].label == "bathroom"
    det.update(room_cells(range(0, 10), range(10, 20)), np.zeros(2), 2, rng)  # all of room 2
    assert 2 not in det.rooms
    det.update(room_cells(range(4, 10), range(20, 30)), np.zeros(2), 3, rng)  # no room
    assert set(det.rooms) == {3}
