"""The robot in the world: scan, motion along paths and recognition (SPEC §3, §4.11)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, TargetSpec
from alcon.sim.scene import Scene
from alcon.sim.simulation import Simulation
from alcon.world.grid import FREE, OCCUPIED, Grid
from alcon.world.workspace import Workspace, WorldObject

SQRT2 = math.sqrt(2.0)


def spec_for(scene: Scene, start: tuple[int, int], yaw: float = 0.0, target: int = 0) -> EpisodeSpec:
    """A hand-made episode: start cell and heading, the target's PVP placed on the start itself."""
    frame = scene.grid.frame
    xy = frame.cell_to_world(start)
    obj = scene.workspace.objects[target]
    t = TargetSpec(
        target, obj.label, obj.center_xy, obj.size_xy, start, (float(xy[0]), float(xy[1])),
        1.0, (float(xy[0]), float(xy[1])), 0.0, False,
    )
    return EpisodeSpec(0, 0, scene.workspace.name, start, (float(xy[0]), float(xy[1])), yaw, (t,), 0.0)


def open_room(size: int = 81) -> Scene:
    """A ``size`` x ``size`` room (one-cell wall; columns 0..size-1) and, east of its wall, a closed
    compartment (columns size..size+11) holding the target vase, which the robot never sees."""
    cells = np.full((size, size + 12), FREE, dtype=np.uint8)
    cells[0, :] = cells[-1, :] = OCCUPIED
    cells[:, 0] = cells[:, size - 1] = cells[:, -1] = OCCUPIED
    res = 0.1
    vase = WorldObject(0, "vase", ((size + 5.5) * res, (size // 2 + 0.5) * res), (0.1, 0.1), solid=False)
    return Scene(Workspace("room", Grid.from_cells(cells), objects=(vase,)))


def sim_at(scene: Scene, start: tuple[int, int], yaw: float = 0.0, **cfg: float) -> Simulation:
    return Simulation(scene, spec_for(scene, start, yaw), EpisodeConfig(**cfg), np.random.default_rng(0))  # type: ignore[arg-type]


def test_scan_maps_the_full_disk_around_the_robot() -> None:
    scene = open_room(81)
    sim = sim_at(scene, (40, 40), yaw=0.3)
    sim.scan()
    rr, cc = np.mgrid[0:81, 0:93]
    disk = np.hypot(rr - 40, cc - 40) <= 32 + 1e-9
    assert (sim.internal.known == disk).all()
    assert (sim.internal.grid.cells[disk] == FREE).all()
    assert sim.path_m == 0.0 and sim.cell == (40, 40)


def test_scan_in_a_small_room_maps_the_whole_ring_of_walls() -> None:
    scene = open_room(21)
    sim = sim_at(scene, (10, 10))
    sim.scan()
    cells = sim.internal.grid.cells[:, :21]
    known = sim.internal.known[:, :21]
    assert not sim.internal.known[:, 21:].any()  # the compartment behind the east wall
    ring = np.zeros((21, 21), dtype=bool)
    ring[0, :] = ring[-1, :] = ring[:, 0] = ring[:, -1] = True
    # The four corner cells are seen only through the point where two wall cells meet: they may
    # stay unknown. Everything else of the ring is mapped as a wall, the inside as free.
    corners = np.zeros((21, 21), dtype=bool)
    corners[[0, 0, -1, -1], [0, -1, 0, -1]] = True
    assert known[~corners].all()
    assert (cells[ring & ~corners] == OCCUPIED).all()
    assert (cells[~ring] == FREE).all()
    assert (cells[corners] != FREE).all()
    assert not sim.success


def test_a_single_view_is_not_a_scan() -> None:
    scene = open_room(81)
    sim = sim_at(scene, (40, 40), scan_views=1)
    sim.scan()
    assert sim.internal.known.sum() == len(scene.sensor.visible_cells((40, 40), 0.0))


def test_view_distances_record_how_close_each_cell_was_seen() -> None:
    # A scan in open space sees the disk of radius 32 cells, each cell from its own distance.
    scene = open_room(81)
    sim = sim_at(scene, (40, 40))
    sim.scan()
    view_m = sim.observation().view_distance_m
    rr, cc = np.mgrid[0:81, 0:93]
    dist_m = np.hypot(rr - 40, cc - 40) * 0.1
    disk = dist_m <= 3.2 + 1e-9
    assert np.allclose(view_m[disk], dist_m[disk]) and np.isinf(view_m[~disk]).all()
    # One view facing east (+x, +col), then a step 1 m east: a cell 2 m ahead of the start was
    # seen from 2 m, then from 1 m; the cell 1 m behind the start was never seen.
    view = sim_at(scene, (40, 40), scan_views=1)
    view.observe()
    assert view.observation().view_distance_m[40, 60] == pytest.approx(2.0)
    view.cell = (40, 50)
    view.observe()
    obs = view.observation()
    assert obs.view_distance_m[40, 60] == pytest.approx(1.0)
    assert np.isinf(obs.view_distance_m[40, 30])
    assert obs.view_distance_m is view.views.view_distance_m  # a live view, derived when asked
    assert obs.visited_cells.tolist() == [[40, 40], [40, 50]]
    assert view.view_poses == [pytest.approx((4.05, 4.05, 0.0)), pytest.approx((5.05, 4.05, 0.0))]


def test_follow_accumulates_straight_and_diagonal_steps() -> None:
    scene = open_room(81)
    sim = sim_at(scene, (40, 40))
    path = np.array([[40, 40], [40, 41], [41, 42], [42, 43], [42, 44], [42, 45], [43, 44]])
    moved = sim.follow(path)
    assert moved == 6
    assert sim.cell == (43, 44)
    assert sim.path_m == pytest.approx(0.3 + 3 * 0.1 * SQRT2)
    assert sim.trajectory == [tuple(p) for p in path.tolist()]


def test_follow_without_the_start_cell_is_the_same_motion() -> None:
    scene = open_room(81)
    sim = sim_at(scene, (40, 40))
    sim.follow(np.array([[40, 41], [40, 42], [41, 43]]))
    assert sim.cell == (41, 43)
    assert sim.path_m == pytest.approx(0.2 + 0.1 * SQRT2)


def test_follow_heads_along_the_motion_and_maps_ahead() -> None:
    scene = open_room(81)
    sim = sim_at(scene, (40, 10), yaw=math.pi)  # facing west, away from the path
    sim.follow(np.array([[40, c] for c in range(10, 41)]))
    assert sim.yaw_rad == pytest.approx(0.0)
    assert sim.path_m == pytest.approx(3.0)
    # Views were taken along the way, facing east: the cell 3.2 m ahead of the end is known.
    assert sim.internal.known[40, 72] and not sim.internal.known[40, 73]
    assert sim.trajectory[-1] == (40, 40) and len(sim.trajectory) == 31
    assert not sim.internal.known[40, 5]  # behind the start, never faced


def test_follow_stops_before_a_truly_non_traversable_cell() -> None:
    scene = open_room(41)
    cells = scene.grid.cells
    assert cells[20, 30] == FREE
    # Column 40 is the east wall: column 39 touches it, column 38 is 0.2 m away and traversable.
    assert scene.traversable[20, 38] and not scene.traversable[20, 39]
    sim = sim_at(scene, (20, 30))
    moved = sim.follow(np.array([[20, c] for c in range(30, 41)]))
    assert moved == 8
    assert sim.cell == (20, 38)
    assert sim.path_m == pytest.approx(0.8)
    # The bump made the robot look at what stopped it.
    assert sim.internal.grid.cells[20, 40] == OCCUPIED


def test_budget_ends_a_long_drive() -> None:
    scene = open_room(81)
    sim = sim_at(scene, (40, 5), max_path_m=1.0)
    sim.follow(np.array([[40, c] for c in range(5, 76)]))
    # The budget is checked at each view (at most 0.3 m apart): the drive ends at the first view
    # at or past 1.0 m.
    assert 1.0 - 1e-9 <= sim.path_m <= 1.0 + 0.3 + 1e-6
    assert sim.out_of_budget and sim.done and not sim.success
    sim2 = sim_at(scene, (40, 5), max_decisions=2)
    sim2.decisions = 2
    assert sim2.out_of_budget


def solid_box_scene(wall: bool = False) -> tuple[Scene, WorldObject]:
    """81 x 81 room, a solid 0.4 x 0.4 m box filling rows 38..41, cols 50..53 (x 5.0..5.4 m)."""
    box = WorldObject(0, "armchair", (5.2, 4.0), (0.4, 0.4))
    cells = np.full((81, 81), FREE, dtype=np.uint8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = OCCUPIED
    cells[38:42, 50:54] = OCCUPIED
    if wall:
        cells[30:50, 45] = OCCUPIED
    ws = Workspace("box", Grid.from_cells(cells), objects=(box,))
    assert ws.object_cells(box).tolist() == [[r, c] for r in range(38, 42) for c in range(50, 54)]
    return Scene(ws), box


@pytest.mark.parametrize(
    ("col", "yaw", "success"),
    [
        (36, 0.0, True),  # robot x 3.65: 1.35 m from the box, facing it
        (34, 0.0, True),  # 1.55 m
        (33, 0.0, False),  # 1.65 m: too far even though it is seen
        (36, math.pi, False),  # 1.35 m but facing away
        (36, math.pi / 2, False),  # facing north: the box is 90 degrees off
    ],
)
def test_success_needs_the_target_within_1_6_m_and_in_view(col: int, yaw: float, success: bool) -> None:
    scene, box = solid_box_scene()
    sim = Simulation(scene, spec_for(scene, (40, col), yaw), EpisodeConfig(), np.random.default_rng(0))
    sim.observe()
    assert box.distance_m(sim.world_xy) == pytest.approx((50 - col) * 0.1 - 0.05)
    assert sim.success is success
    assert sim.done is success


def test_a_wall_between_robot_and_target_prevents_success() -> None:
    scene, _ = solid_box_scene(wall=True)
    sim = Simulation(scene, spec_for(scene, (40, 40)), EpisodeConfig(), np.random.default_rng(0))
    sim.scan()
    assert not sim.success


def test_driving_up_to_the_target_succeeds_and_stops_at_once() -> None:
    scene, _ = solid_box_scene()
    sim = Simulation(scene, spec_for(scene, (40, 10)), EpisodeConfig(), np.random.default_rng(0))
    moved = sim.follow(np.array([[40, c] for c in range(10, 48)]))
    assert sim.success
    # Column 34 (x 3.45 m) is the first within 1.6 m of the box (x >= 5.0 m). The robot stops at
    # the first view from there on: views come at least every 0.3 m, so at column 34 or 35.
    assert sim.cell[0] == 40 and sim.cell[1] in (34, 35)
    assert moved == sim.cell[1] - 10
    assert sim.path_m == pytest.approx(moved * 0.1)


def test_observation_carries_the_robots_own_knowledge() -> None:
    scene, _ = solid_box_scene()
    sim = Simulation(scene, spec_for(scene, (40, 10)), EpisodeConfig(), np.random.default_rng(0))
    sim.scan()
    obs = sim.observation()
    assert obs.cell == (40, 10)
    assert obs.world_xy == pytest.approx((1.05, 4.05))
    assert obs.target_labels == ("armchair",)
    assert obs.internal is sim.internal.grid
    assert obs.visited_cells.tolist() == [[40, 10]]  # the scan's views, all from the start
    assert len(sim.view_poses) == 9
    assert obs.decision == 0


def test_views_come_every_quarter_metre() -> None:
    scene = open_room(81)
    sim = sim_at(scene, (40, 10))
    count = {"n": 0}
    observe = sim.observe

    def counting() -> np.ndarray:
        count["n"] += 1
        return observe()

    sim.observe = counting  # type: ignore[method-assign]
    sim.follow(np.array([[40, c] for c in range(10, 41)]))  # 3.0 m
    assert count["n"] == 12
