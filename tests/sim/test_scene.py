"""A scene on the planning grid with its ground truth on the true map (SPEC §2, §5, §14).

The corridor of ``tests/conftest.py`` (1.2 m x 10 m, a refrigerator with box x 9.5..9.9 m) made at
0.05 m and 0.025 m by repeating each 0.1 m cell: on the planning grid it is the 0.1 m corridor
again; ground truth is judged on the fine map.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

import alcon.sim.scene as scene_module
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, TargetSpec, sample_episode
from alcon.sim.lidar import Lidar, LidarConfig
from alcon.sim.robot import RobotModel
from alcon.sim.scene import ByteLru, Scene
from alcon.sim.sensor import FovSensor
from alcon.sim.simulation import Simulation
from alcon.world.grid import FREE, OCCUPIED, Grid
from alcon.world.workspace import Workspace, WorldObject


def upsample(ws: Workspace, factor: int) -> Workspace:
    """``ws`` with each cell as ``factor`` x ``factor`` cells (the fine test maps)."""
    g = ws.grid
    cells = np.repeat(np.repeat(g.cells, factor, axis=0), factor, axis=1)
    rooms = None if ws.room_ids is None else np.repeat(np.repeat(ws.room_ids, factor, axis=0), factor, axis=1)
    return replace(ws, grid=Grid.from_cells(cells, g.resolution_m / factor, g.frame.origin_xy), room_ids=rooms)


@pytest.fixture(scope="module")
def fine(corridor: Callable[..., Workspace]) -> Scene:
    return Scene(upsample(corridor(with_rooms=True), 2))


def test_a_map_at_the_planning_resolution_is_its_own_truth(corridor: Callable[..., Workspace]) -> None:
    scene = Scene(corridor())
    assert scene.same_grid and scene.workspace.grid is scene.truth.grid
    assert scene.traversable is scene.truth.traversable and scene.sensor is scene.truth.sensor
    assert scene.truth_cell((5, 30)).tolist() == [5, 30]


def test_the_robot_lives_on_the_planning_grid(fine: Scene, corridor: Callable[..., Workspace]) -> None:
    coarse = Scene(corridor(with_rooms=True))
    assert not fine.same_grid
    assert fine.grid.resolution_m == 0.1 and fine.truth.grid.resolution_m == 0.05
    assert (fine.grid.cells == coarse.grid.cells).all()
    assert (fine.traversable == coarse.traversable).all()
    assert fine.workspace.room_ids is not None and coarse.workspace.room_ids is not None
    assert (fine.workspace.room_ids == coarse.workspace.room_ids).all()
    assert (fine.object_id == coarse.object_id).all()


def test_success_regions_and_distances_are_judged_on_the_true_map(fine: Scene, corridor: Callable[..., Workspace]) -> None:
    # Fine cell k's centre is at x = (k + 0.5) * 0.05; within 1.6 m of the box (x >= 7.9 m) from k = 158.
    region = fine.success_region(0)
    assert region[:, 1].min() == 158
    # Robot centres keep 0.18 m from the walls' fine cell centres (y 0.075 and 1.125): rows 5..18.
    assert region[:, 0].min() == 5 and region[:, 0].max() == 18
    # Planning cell (5, 30) has its centre (3.05, 0.55) in fine cell (11, 61): 97 cells from column 158.
    assert fine.truth_cell((5, 30)).tolist() == [11, 61]
    assert fine.goal_field([0]).distance_m[11, 61] == pytest.approx(97 * 0.05)
    # The distance to goal of a planning cell is that of the nearest of its fine cells: at 0.05 m
    # columns 60 and 61; at 1/30 m (region from column 237) columns 90..92, whose centre is in 91.
    assert fine.goal_distance_m([0])[5, 30] == pytest.approx(97 * 0.05)
    third = Scene(upsample(corridor(), 3))
    assert third.truth_cell((5, 30)).tolist() == [16, 91]
    assert third.goal_field([0]).distance_m[16, 91] == pytest.approx((237 - 91) / 30)
    assert third.goal_distance_m([0])[5, 30] == pytest.approx((237 - 92) / 30)


def test_episodes_start_on_the_planning_grid_and_measure_l_on_the_truth(fine: Scene) -> None:
    config = EpisodeConfig(min_start_distance_m=4.0, max_start_distance_m=6.0)
    for k in range(6):
        spec = sample_episode(fine, config, np.random.default_rng(k))
        assert spec is not None
        r, c = spec.start_cell
        assert fine.traversable[r, c]
        assert spec.start_xy == pytest.approx(tuple(fine.grid.cell_to_world((r, c))))
        truth = fine.truth.grid.world_to_cell(np.array(spec.start_xy))
        assert truth[1] in (2 * c, 2 * c + 1) and truth[0] in (2 * r, 2 * r + 1)
        assert spec.shortest_m == pytest.approx((158 - truth[1]) * 0.05)
        t = spec.targets[0]
        assert fine.truth.grid.world_to_cell(np.array(t.pvp_xy))[1] >= 158  # a fine success-region cell
        assert t.pvp_cell == tuple(fine.grid.world_to_cell(np.array(t.pvp_xy)).tolist())


def box_room(factor: int) -> Scene:
    """81 x 81 cells of 0.1 m with a solid 0.4 m box at x 5.0..5.4 m (test_simulation's), made finer."""
    box = WorldObject(0, "armchair", (5.2, 4.0), (0.4, 0.4))
    cells = np.full((81, 81), FREE, dtype=np.uint8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = OCCUPIED
    cells[38:42, 50:54] = OCCUPIED
    return Scene(upsample(Workspace("box", Grid.from_cells(cells), objects=(box,)), factor))


@pytest.mark.parametrize(("col", "yaw", "success"), [(34, 0.0, True), (33, 0.0, False), (34, math.pi, False)])
def test_recognition_is_judged_on_the_true_map(col: int, yaw: float, success: bool) -> None:
    scene = box_room(2)
    xy = scene.grid.cell_to_world((40, col))
    t = TargetSpec(0, "armchair", (5.2, 4.0), (0.4, 0.4), (40, col), (float(xy[0]), float(xy[1])), 1.0,
                   (float(xy[0]), float(xy[1])), 0.0, False)
    spec = EpisodeSpec(0, 0, "box", (40, col), (float(xy[0]), float(xy[1])), yaw, (t,), 0.0)
    sim = Simulation(scene, spec, EpisodeConfig(), np.random.default_rng(0))
    sim.observe()
    # 1.55 m and 1.65 m from the box's west face (x 5.0 m); facing away sees nothing of it.
    assert sim.success is success
    assert scene.truth.recognises(xy, yaw, np.array([0])) is success


def test_a_byte_bounded_cache_drops_the_least_recently_used_entry() -> None:
    cache: ByteLru[str, bytes] = ByteLru(10, len)
    cache.put("a", b"aaaa")
    cache.put("b", b"bbbb")
    assert cache.get("a") == b"aaaa"  # a is now the most recently used: b goes first
    cache.put("c", b"cccc")  # 12 bytes > 10
    assert list(cache) == ["a", "c"] and cache.nbytes == 8
    cache.put("d", b"d" * 25)  # larger than the budget: kept, alone
    assert list(cache) == ["d"] and cache.nbytes == 25
    assert cache.get("a") is None
    assert cache.get_or_make("e", lambda: b"ee") == b"ee" and list(cache) == ["e"]


def test_a_value_that_grew_counts_at_its_new_size() -> None:
    grows = bytearray(b"xx")
    cache: ByteLru[str, bytearray] = ByteLru(10, len)
    cache.put("grows", grows)
    cache.put("other", bytearray(b"yyyy"))
    cache.get("grows")
    grows.extend(b"x" * 6)  # 8 bytes now, in use since its last touch
    cache.put("new", bytearray(b"z"))  # 8 + 4 + 1 > 10: the least recently used ("other") goes
    assert list(cache) == ["grows", "new"] and cache.nbytes == 9


def test_a_scene_reports_its_memory_by_part(corridor: Callable[..., Workspace]) -> None:
    scene = Scene(corridor())
    # 12 x 100 cells: the uint8 grid, the mask, int16 object ids, and the sensor's opacity padded by
    # ceil(3.2 m / 0.1 m) + 1 = 33 cells on each side: 78 x 166 cells.
    assert scene.sensor.rays.pad == 33 and scene.object_id.dtype == np.int16
    assert scene.memory() == {"workspace": 1200, "traversable": 1200, "sensor": 78 * 166, "object_id": 2400,
                              "object_cells": 0, "success_regions": 0, "goal_fields": 0}
    region = scene.success_region(0)
    scene.goal_field([0])
    # The region is 8 rows x 16 columns of int64 cell pairs; a goal field is a float64 distance and an
    # int8 step per cell; the graph is the mask itself.
    assert region.shape == (128, 2)
    memory = scene.memory()
    assert (memory["success_regions"], memory["goal_fields"], memory["graph"]) == (128 * 16, 1200 * 9, 0)
    assert scene.nbytes == 1200 + 1200 + 78 * 166 + 2400 + 128 * 16 + 1200 * 9
    rooms = Scene(corridor(with_rooms=True)).memory()
    assert rooms["workspace"] == 1200 + 4 * 1200  # plus the int32 room ids


def test_a_scene_senses_with_its_robots_camera_whatever_sensor_it_is(corridor: Callable[..., Workspace]) -> None:
    camera, lidar = Scene(corridor()), Scene(corridor(), RobotModel(fov=LidarConfig(range_m=3.2)))
    assert isinstance(camera.sensor, FovSensor) and isinstance(lidar.sensor, Lidar)
    assert lidar.memory()["sensor"] == 2 * 1200  # the opacity and its clearance, one byte a cell each
    # In the open corridor both see the fridge's face from every cell within 1.6 m of its box; only
    # the lidar sees it with its back turned, 1.2 m west of the box (x 9.7 - 0.2 - 1.2 m).
    assert np.array_equal(camera.success_region(0), lidar.success_region(0))
    assert camera.truth.recognises((8.3, 0.6), 0.0, np.array([0])) and lidar.truth.recognises((8.3, 0.6), math.pi, np.array([0]))
    assert not camera.truth.recognises((8.3, 0.6), math.pi, np.array([0]))


def test_a_scenes_graphs_are_built_when_first_asked_for(corridor: Callable[..., Workspace]) -> None:
    scene = Scene(corridor())
    assert scene.graph_if_built() is None and scene.truth.graph_if_built() is None
    graph = scene.graph
    assert scene.graph_if_built() is graph and scene.truth.graph_if_built() is graph  # one grid, one graph
    fine = Scene(upsample(corridor(), 2))
    planning = fine.graph
    assert fine.graph_if_built() is planning and fine.truth.graph_if_built() is None  # the truth's: not yet
    assert planning.mask.shape == (12, 100) and fine.truth.graph.mask.shape == (24, 200)
    assert fine.memory()["truth.graph"] == 0  # the graph is its mask, counted as the traversable area


def test_a_fine_map_reports_the_planning_grid_and_the_truth_apart(fine: Scene) -> None:
    memory = fine.memory()
    assert memory["traversable"] == 1200 and memory["truth.traversable"] == 4 * 1200
    assert memory["workspace"] == 1200 + 4 * 1200 and memory["truth.workspace"] == 4 * (1200 + 4 * 1200)


def test_goal_fields_are_bounded_by_bytes(corridor: Callable[..., Workspace], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(scene_module, "GOAL_FIELD_CACHE_BYTES", 2 * 1200 * 9)  # two fields of 10 800 bytes
    scene = Scene(corridor())
    first = scene.goal_field([0])
    assert scene.goal_field([0]) is first  # cached
    scene.goal_field([0, 0])  # another key (the same sources): two fields fit
    assert scene.memory()["goal_fields"] == 2 * 1200 * 9
    scene.goal_field([0, 0, 0])  # a third pushes out the least recently used, [0]
    assert scene.memory()["goal_fields"] == 2 * 1200 * 9
    again = scene.goal_field([0])  # made again, equal
    assert again is not first and np.array_equal(again.distance_m, first.distance_m)
    assert scene.goal_field([0, 0, 0]) is scene.goal_field([0, 0, 0])  # [0, 0] went this time
def closet_scene(flush_wall: bool = True, wall_in_front: bool = False) -> Scene:
    """A 1.0 x 0.3 m closet on a 4 m square room of 0.1 m cells (issue 17's reproduction): rows
    20..22, columns 5..14; its front (y = 2.0 m, row 19.5) continues as a wall over columns 15..30
    (``flush_wall``); a wall over columns 1..25 of row 18 hides it from the room in front
    (``wall_in_front``)."""
    cells = np.full((40, 40), FREE, np.uint8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = OCCUPIED
    cells[20:23, 5:15] = OCCUPIED
    if flush_wall:
        cells[20:23, 15:31] = OCCUPIED
    if wall_in_front:
        cells[18, 1:26] = OCCUPIED
    box = WorldObject(id=0, label="closet", center_xy=(1.0, 2.15), size_xy=(1.0, 0.3))
    return Scene(Workspace(name="closet", grid=Grid.from_cells(cells, 0.1), objects=(box,)))


def test_a_face_flush_with_a_wall_is_seen_at_grazing_incidence(rays_clear: Callable[..., tuple[bool, bool, bool]]) -> None:
    flush, alone = closet_scene(), closet_scene(flush_wall=False)
    region = {(int(r), int(c)) for r, c in flush.success_region(0)}
    # 0.25 m in front of the face, 0.43 .. 0.70 m from the box: from (17, 18) the ray to the centre
    # of the corner cell (20, 14) crosses row 19.5 at column 14.7, in the wall cell (20, 15), but
    # the ray to the middle of its front side, (19.5, 14), stays in rows 17..19. Its incidence,
    # atan(2.5 / 4), is 32°; from (17, 21) it is 20°.
    assert {(17, 18), (17, 19), (17, 20), (17, 21)} <= region
    assert rays_clear(flush.opaque, (17, 18), (3, -4)) == (False, True, False)
    assert flush.sensor.line_of_sight(np.array([[17, 18]]), np.array([[20, 14]])).tolist() == [True]
    # Wherever the robot fits beside the wall, the wall changes nothing.
    assert region == {(int(r), int(c)) for r, c in alone.success_region(0) if flush.traversable[r, c]}
    assert flush.truth.recognises(flush.grid.cell_to_world((17, 21)), math.atan2(3, -7), np.array([0]))  # facing (20, 14)


def test_an_object_behind_a_wall_is_not_seen() -> None:
    hidden = closet_scene(wall_in_front=True)
    region = hidden.success_region(0)
    assert len(region) and region[:, 0].min() > 18  # seen from beside it and behind it only
    # A ray from the room in front (rows up to 17) must pass the wall's end (column 25.5) and reach
    # the front side (row 19.5) by column 14.5: one row in 11 columns, so it would start more than
    # 16 columns right of the wall's end, beyond the room.
    room = np.argwhere(hidden.traversable[:18])
    closet = hidden.truth.object_cells(0)
    pairs = hidden.truth.sensor.line_of_sight(np.repeat(room, len(closet), axis=0), np.tile(closet, (len(room), 1)))
    assert len(room) > 300 and not pairs.any()
    assert not hidden.truth.recognises(hidden.grid.cell_to_world((16, 18)), math.pi / 2, np.array([0]))


def test_an_anchor_keeps_the_component_holding_it_not_the_largest() -> None:
    cells = np.full((20, 40), OCCUPIED, np.uint8)
    cells[1:19, 1:25] = FREE  # the large room: columns 1-24
    cells[1:19, 27:39] = FREE  # a smaller one behind a two-cell wall: columns 27-38
    ws = Workspace("two", Grid.from_cells(cells))
    large, small = Scene(ws), Scene(ws, anchor_xy=(3.3, 1.0))  # column 33, row 10
    assert large.traversable[10, 10] and not large.traversable[10, 33]
    assert small.traversable[10, 33] and not small.traversable[10, 10]
    assert small.truth.traversable[10, 33] and not small.truth.traversable[10, 10]
    assert not Scene(ws, anchor_xy=(2.55, 1.0)).traversable.any()  # the anchor on the wall: no component
