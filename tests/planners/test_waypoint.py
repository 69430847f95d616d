"""The waypoint-planner module a robot stack calls (SPEC §14).

The hand-drawn internal map (30 x 60 cells of 0.1 m) is a known corridor, rows 10..19 x columns
10..49, between walls on rows 9 and 20 and open at both ends. The robot stands on cell (15, 20),
at (2.05, 1.55) m. The nearest-frontier planner's two frontier clusters are the corridor's ends:
the west one (column 10, 1.04 m away) costs 3 x 1.04 - 1.0 and the east one (column 49, 2.94 m)
3 x 2.94 - 1.0, so the west one is chosen; its goal is the cell nearest its centroid, (14, 10).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

import alcon
from alcon.errors import AlconError
from alcon.eval.runner import RunConfig, episode_row, episode_spec, run_episode, scene_for
from alcon.planners.waypoint import Candidate, ObjectDetection, Waypoint, WaypointPlanner, play_episode
from alcon.sim.episodes import EpisodeConfig
from alcon.sim.robot import RobotModel
from alcon.sim.simulation import Simulation
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.map_io import RosMap, grid_to_rosmap, rosmap_to_grid

ROBOT = (2.05, 1.55, 0.0)
FRIDGE = [Candidate(4.5, 1.5, "refrigerator", 1.0)]


def corridor_cells() -> np.ndarray:
    cells = np.full((30, 60), UNKNOWN, np.uint8)
    cells[9, 5:55] = OCCUPIED
    cells[20, 5:55] = OCCUPIED
    cells[10:20, 10:50] = FREE
    return cells


def ros(cells: np.ndarray, resolution_m: float = 0.1, origin_xy: tuple[float, float] = (0.0, 0.0)) -> RosMap:
    return grid_to_rosmap(Grid.from_cells(cells, resolution_m, origin_xy))


def finer(cells: np.ndarray, factor: int) -> np.ndarray:
    return np.repeat(np.repeat(cells, factor, axis=0), factor, axis=1)


def started(planner: str = "nf", **options: object) -> WaypointPlanner:
    wp = WaypointPlanner(planner, **options)
    wp.start(ros(corridor_cells()), FRIDGE)
    return wp


def test_the_module_is_public_and_typed() -> None:
    assert alcon.WaypointPlanner is WaypointPlanner and alcon.Waypoint is Waypoint
    assert alcon.Candidate is Candidate and alcon.ObjectDetection is ObjectDetection
    assert inspect.signature(WaypointPlanner).parameters["planner"].default == "alcon+"
    assert dataclasses.is_dataclass(alcon.WaypointConfig)


def test_a_step_returns_the_nearest_frontier_in_the_maps_frame() -> None:
    wp = started()
    w = wp.step(ros(corridor_cells()), ROBOT)
    assert wp.choice is not None and wp.choice.cell == (14, 10)
    assert (w.x, w.y) == pytest.approx((1.05, 1.45)) and w.reason == "frontier" and w.look_at_xy is None
    assert w.yaw is not None and -math.pi <= w.yaw <= math.pi
    path = wp.path_xy()
    assert path[0] == pytest.approx((2.05, 1.55)) and path[-1] == pytest.approx((1.05, 1.45))
    assert len(path) == 11  # ten steps west, one of them diagonal


@pytest.mark.parametrize(("factor", "xy"), [(2, (1.025, 1.425)), (4, (1.0375, 1.4375))])
def test_a_finer_map_gives_the_same_waypoint_on_one_of_its_own_cells(factor: int, xy: tuple[float, float]) -> None:
    # The 0.05 m and 0.025 m maps resample to the 0.1 m corridor: the same planning cell (14, 10),
    # returned as the first (by row, then column) of its free fine cells nearest the cell's centre
    # (1.05, 1.45): at 0.05 m the four centres 1.025/1.075 x 1.425/1.475 tie; at 0.025 m the
    # four centres 1.0375/1.0625 x 1.4375/1.4625 do.
    coarse = started().step(ros(corridor_cells()), ROBOT)
    wp = started()
    w = wp.step(ros(finer(corridor_cells(), factor), 0.1 / factor), ROBOT)
    assert wp.choice is not None and wp.choice.cell == (14, 10)
    assert (w.x, w.y) == pytest.approx(xy)
    assert w.yaw == pytest.approx(coarse.yaw) and w.reason == coarse.reason
    assert wp.decision is not None and wp.decision.obs.internal.resolution_m == 0.1


def test_a_detected_landmark_is_approached_and_faced() -> None:
    # The fridge's box x 4.3..4.7 m: the reachable cell nearest the robot within 1.2 m of it is
    # (15, 31), x 3.15 m; the robot then faces the box's nearest point (4.3, 1.55).
    wp = started()
    w = wp.step(ros(corridor_cells()), ROBOT, [ObjectDetection("refrigerator", (4.5, 1.5), (0.4, 0.4))])
    assert w == Waypoint(pytest.approx(3.15), pytest.approx(1.55), pytest.approx(0.0), "approach target", (4.3, 1.55))
    unsure = ObjectDetection("refrigerator", (4.5, 1.5), (0.4, 0.4), score=0.2)
    ignored = started(min_score=0.5).step(ros(corridor_cells()), ROBOT, [unsure])
    assert ignored.reason == "frontier"


def test_a_flat_map_with_width_and_height_and_a_ros_message_are_read_alike() -> None:
    cells = corridor_cells()
    data = ros(cells).data
    flat = SimpleNamespace(data=data.ravel().tolist(), width=60, height=30, resolution=0.1, origin=(0.0, 0.0, 0.0))
    msg = SimpleNamespace(
        data=data.ravel().tolist(),
        info=SimpleNamespace(resolution=0.1, width=60, height=30,
                             origin=SimpleNamespace(position=SimpleNamespace(x=0.0, y=0.0), orientation=SimpleNamespace(z=0.0, w=1.0))),
    )
    expected = started().step(ros(cells), ROBOT)
    assert started().step(flat, ROBOT) == expected
    assert started().step(msg, ROBOT) == expected


@pytest.mark.parametrize(("occupied", "free"), [(0.65, 0.196), (0.5, 0.5), (0.3, 0.6)])
def test_maps_are_classified_as_map_saver_does(occupied: float, free: float) -> None:
    rng = np.random.default_rng(2)
    data = rng.integers(-128, 128, (30, 60)).astype(np.int8)
    m = RosMap(data, 0.1, (0.0, 0.0, 0.0), occupied_thresh=occupied, free_thresh=free)
    wp = started()
    wp.step(m, ROBOT)
    assert wp.decision is not None
    assert (wp.decision.obs.internal.cells == rosmap_to_grid(m).cells).all()
    wp.step(ros(corridor_cells()), ROBOT)  # and resampled the same way from 0.05 m
    fine_map = RosMap(np.repeat(np.repeat(data, 2, axis=0), 2, axis=1), 0.05, (0.0, 0.0, 0.0), occupied_thresh=occupied, free_thresh=free)
    wp.step(fine_map, ROBOT)
    assert (wp.decision.obs.internal.cells == rosmap_to_grid(m).cells).all()


def test_the_protocol_phase_uses_the_random_frontier_planner_first() -> None:
    picks = set()
    for seed in range(8):
        wp = started(seed=seed, warmup_decisions=1)
        wp.step(ros(corridor_cells()), ROBOT)
        assert wp.choice is not None
        picks.add(wp.choice.cell)
    assert picks == {(14, 10), (14, 49)}  # either end, at random (nf would always go west)


def test_a_goal_with_nothing_to_drive_is_blacklisted() -> None:
    # Standing on the west goal (14, 10): it is chosen again, but there is nothing to drive.
    wp = started()
    at_west = (1.05, 1.45, math.pi)
    w = wp.step(ros(corridor_cells()), at_west)
    assert (w.x, w.y) == pytest.approx((1.05, 1.45)) and len(wp.path_xy()) == 1
    wp.step(ros(corridor_cells()), at_west)
    assert wp.choice is not None and wp.choice.cell == (14, 49)


def test_a_goal_reached_twice_is_blacklisted() -> None:
    # Stopping on (14, 12), two cells from the west goal, counts as reaching it; the goal is still
    # the nearest, so it is chosen again; reached a second time, it is given up on.
    wp = started()
    near_west = (1.25, 1.45, math.pi)
    wp.step(ros(corridor_cells()), ROBOT)
    wp.step(ros(corridor_cells()), near_west)
    assert wp.choice is not None and wp.choice.cell == (14, 10) and len(wp.path_xy()) == 3
    wp.step(ros(corridor_cells()), near_west)
    assert wp.choice is not None and wp.choice.cell == (14, 49)


def test_views_become_view_distances_on_the_planning_grid() -> None:
    wp = started()
    wp.observe((2.05, 1.55, 0.0), stamp=1.0)
    wp.observe((2.55, 1.55, 0.0), stamp=2.0)
    wp.step(ros(corridor_cells()), (2.55, 1.55, math.pi))
    assert wp.decision is not None
    obs = wp.decision.obs
    assert obs.visited_cells.tolist() == [[15, 20], [15, 25]]
    assert obs.view_distance_m[15, 45] == pytest.approx(2.0)  # 2 m east of the second view
    assert obs.view_distance_m[15, 22] == pytest.approx(0.2)  # the step's own pose looks west
    assert np.isinf(obs.view_distance_m[5, 5])  # unknown


def test_poses_can_come_with_the_step_instead() -> None:
    a = started()
    a.observe((2.05, 1.55, 0.0))
    a.step(ros(corridor_cells()), ROBOT)
    b = started()
    b.step(ros(corridor_cells()), ROBOT, poses=[(2.05, 1.55, 0.0)])
    assert a.decision is not None and b.decision is not None
    assert (a.decision.obs.view_distance_m == b.decision.obs.view_distance_m).all()


def test_a_changed_map_updates_only_what_changed_and_matches_a_full_resample() -> None:
    wp = started()
    fine = finer(corridor_cells(), 2)
    wp.step(ros(fine, 0.05), ROBOT)
    fine[20:40, 100:104] = FREE  # the corridor opens 0.2 m further east ...
    fine[41, 100] = OCCUPIED  # ... and one fine cell of wall shows up beyond it
    wp.step(ros(fine, 0.05), ROBOT)
    fresh = started()
    fresh.step(ros(fine, 0.05), ROBOT)
    assert wp.decision is not None and fresh.decision is not None
    assert (wp.decision.obs.internal.cells == fresh.decision.obs.internal.cells).all()
    assert wp.decision.obs.internal.cells[20, 50] == OCCUPIED and wp.decision.obs.internal.cells[15, 51] == FREE


def test_a_map_that_outgrows_the_frame_grows_it_and_keeps_the_record_in_place() -> None:
    wp = started(frame_margin_m=1.0)
    wp.observe((2.05, 1.55, 0.0))
    wp.step(ros(corridor_cells()), ROBOT)
    assert wp.decision is not None
    seen = float(wp.decision.obs.view_distance_m[15, 40])  # x 4.05 m, 2 m east of the view
    grown = np.full((30, 70), UNKNOWN, np.uint8)
    grown[:, 10:] = corridor_cells()  # the same map, 1 m more to the west (origin x -1 m)
    with pytest.warns(UserWarning, match="outgrew"):
        w = wp.step(ros(grown, 0.1, (-1.0, 0.0)), ROBOT)
    frame = wp.decision.obs.internal.frame
    assert frame.origin_xy == pytest.approx((-2.0, -1.0)) and frame.resolution_m == 0.1
    cell = frame.world_to_cell((4.05, 1.55))
    assert wp.decision.obs.view_distance_m[cell[0], cell[1]] == pytest.approx(seen) == pytest.approx(2.0)
    assert w.reason == "frontier" and -1.0 <= w.x <= 6.0


def test_face_reads_the_map_on_arrival() -> None:
    wp = started()
    w = wp.step(ros(corridor_cells()), ROBOT)
    assert wp.face(ros(corridor_cells())) == pytest.approx(w.yaw)
    known = corridor_cells()
    known[:, :] = np.where(known == UNKNOWN, OCCUPIED, known)  # everything mapped: no unknown side
    assert wp.face(ros(known)) is None


def test_nothing_left_to_explore_is_done_at_the_robots_pose() -> None:
    cells = corridor_cells()
    cells[10:20, 10] = OCCUPIED
    cells[10:20, 49] = OCCUPIED
    wp = started()
    w = wp.step(ros(cells), ROBOT)
    assert w == Waypoint(2.05, 1.55, None, "done")
    assert len(wp.path_xy()) == 0



# ----------------------------------------------------------------------------------------- what it thinks, a failed goal


def test_the_frontier_clusters_are_given_in_the_maps_frame() -> None:
    # The corridor's two ends: column 10 (x 1.05 m) and column 49 (x 4.95 m), rows 10..19 (y 1.05..1.95 m),
    # each 10 cells (1 m) long, with their goals (14, 10) and (14, 49) at y 1.45 m.
    wp = started()
    assert wp.frontiers_xy() == []  # before the first step
    wp.step(ros(corridor_cells()), ROBOT)
    west, east = wp.frontiers_xy()
    ys = [1.05 + 0.1 * i for i in range(10)]
    assert west.points_xy == pytest.approx(np.array([[1.05, y] for y in ys]))
    assert east.points_xy == pytest.approx(np.array([[4.95, y] for y in ys]))
    assert west.goal_xy == pytest.approx((1.05, 1.45)) and east.goal_xy == pytest.approx((4.95, 1.45))
    assert west.size_m == pytest.approx(1.0) and east.size_m == pytest.approx(1.0)


def test_a_failed_goal_is_given_up_on_and_the_next_step_goes_elsewhere() -> None:
    wp = started()
    w = wp.step(ros(corridor_cells()), ROBOT)
    assert (w.x, w.y) == pytest.approx((1.05, 1.45))
    assert wp.goal_failed() and not wp.goal_failed()  # once per step
    w = wp.step(ros(corridor_cells()), ROBOT)  # the robot did not move
    assert (w.x, w.y) == pytest.approx((4.95, 1.45)) and w.reason == "frontier"
    assert [f.goal_xy for f in wp.frontiers_xy()] == [pytest.approx((4.95, 1.45))]  # the west end is blacklisted


def test_without_a_failed_goal_the_steps_are_unchanged() -> None:
    a, b = started(), started()
    for wp in (a, b):
        wp.step(ros(corridor_cells()), ROBOT)
    b.frontiers_xy(), b.score_map_xy(), b.belief_xy()  # reading them changes nothing
    for wp in (a, b):
        wp.step(ros(corridor_cells()), (1.25, 1.45, math.pi))
    assert a.choice is not None and b.choice is not None and a.choice.cell == b.choice.cell == (14, 10)


def test_a_done_step_has_no_goal_to_give_up_on() -> None:
    cells = corridor_cells()
    cells[10:20, 10] = OCCUPIED
    cells[10:20, 49] = OCCUPIED
    wp = started()
    wp.step(ros(cells), ROBOT)
    assert not wp.goal_failed() and wp.frontiers_xy() == []


def test_a_planner_without_a_score_map_or_belief_shows_none() -> None:
    wp = started("nf")
    assert wp.score_map_xy() is None and wp.belief_xy() is None  # before the first step
    wp.step(ros(corridor_cells()), ROBOT)
    assert wp.score_map_xy() is None and wp.belief_xy() is None


def test_the_score_map_and_the_belief_lie_on_the_planning_grid() -> None:
    pytest.importorskip("torch")
    pytest.importorskip("sentence_transformers")
    wp = WaypointPlanner("alcon+", seed=1)
    wp.start(ros(corridor_cells()), FRIDGE)
    sofa = ObjectDetection("sofa", (3.05, 1.75), (0.8, 0.4), id=3)
    wp.step(ros(corridor_cells()), ROBOT, [sofa])
    assert wp.decision is not None
    frame = wp.decision.obs.internal.frame
    score = wp.score_map_xy()
    assert score is not None and score.frame == frame
    assert np.argwhere(score.values > 0).tolist() == [[17, 30]]  # the sofa's cell: (3.05, 1.75) m
    belief = wp.belief_xy()
    assert belief is not None and wp.choice is not None and wp.choice.reason == "belief"
    assert belief.frame.resolution_m == frame.resolution_m and belief.values.shape == belief.frame.shape
    b = wp.choice.belief
    assert b is not None
    r0, c0 = b.offset
    assert belief.frame.cell_to_world((0, 0)) == pytest.approx(frame.cell_to_world((r0, c0)))
    assert (belief.values == b.mass).all()

# ----------------------------------------------------------------------------------------- bad input


def bad_cases() -> list[tuple[str, dict[str, object], str]]:
    good = ros(corridor_cells())
    origin = (0.0, 0.0, 0.0)
    return [
        ("empty map", {"internal_map": RosMap(np.zeros((0, 0), np.int8), 0.1, (0.0, 0.0, 0.0))}, "empty"),
        ("NaN pose", {"pose": (float("nan"), 1.0, 0.0)}, "finite"),
        ("pose outside the map", {"pose": (7.0, 1.5, 0.0)}, "outside the internal map"),
        ("resolution 0", {"internal_map": SimpleNamespace(data=good.data, resolution=0.0, origin=origin)}, "resolution must be > 0"),
        ("resolution < 0", {"internal_map": SimpleNamespace(data=good.data, resolution=-0.05, origin=origin)}, "resolution must be > 0"),
        ("data length", {"internal_map": SimpleNamespace(data=list(good.data.ravel())[:-1], width=60, height=30,
                                                          resolution=0.1, origin=(0.0, 0.0, 0.0))}, "not width x height"),
        ("detection without a label", {"detections": [ObjectDetection("", (1.0, 1.0), (0.2, 0.2))]}, "no label"),
        ("pose history outside", {"poses": [(2.0, 1.5, 0.0), (-1.0, 1.5, 0.0)]}, "entry 1"),
        ("a path as the map", {"internal_map": "internal.yaml"},
         r"^the internal map is a path \(internal\.yaml\), not an occupancy grid: read it with alcon\.read_ros_map$"),
        ("float data", {"internal_map": SimpleNamespace(data=good.data / 100.0, resolution=0.1, origin=origin)},
         r"data must be integer occupancy \(-1 unknown, 0\.\.100\), got float64: convert it first, e\.g\. np\.where\("),
        ("yaw in degrees", {"pose": (2.05, 1.55, 90.0)}, r"^pose yaw 90 lies outside \[-2π, 2π\]: radians expected"),
        ("history yaw in degrees", {"poses": [(2.0, 1.5, 0.0), (2.0, 1.5, -270.0)]}, r"^pose history entry 1 yaw -270 .*radians expected"),
        ("yaw just past 2π", {"pose": (2.05, 1.55, 2 * math.pi + 1e-6)}, "radians expected"),
    ]


@pytest.mark.parametrize(("case", "change", "match"), bad_cases(), ids=[c[0] for c in bad_cases()])
def test_bad_step_input_is_refused_and_changes_nothing(case: str, change: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"internal_map": ros(corridor_cells()), "pose": ROBOT, "detections": (), "poses": ()}
    wp, twin = started(), started()
    wp.observe((2.05, 1.55, 0.0))
    twin.observe((2.05, 1.55, 0.0))
    with pytest.raises(AlconError, match=match) as err:
        wp.step(**{**args, **change})  # type: ignore[arg-type]
    assert "\n" not in str(err.value)
    assert wp.step(**args) == twin.step(**args)  # type: ignore[arg-type]
    assert wp.decision is not None and twin.decision is not None
    assert (wp.decision.obs.view_distance_m == twin.decision.obs.view_distance_m).all()
    assert wp.decision.obs.decision == twin.decision.obs.decision == 0


def test_k_below_zero_and_candidates_without_k_are_refused() -> None:
    wp = WaypointPlanner("nf")
    with pytest.raises(AlconError, match="K must be >= 0"):
        wp.start(ros(corridor_cells()), [Candidate(4.5, 1.5, "refrigerator", -0.5)])
    with pytest.raises(AlconError, match="K must be >= 0"):
        wp.start(ros(corridor_cells()), [Candidate(4.5, 1.5, "refrigerator")], k_m=-1.0)
    with pytest.raises(AlconError, match="no K"):
        wp.start(ros(corridor_cells()), [Candidate(4.5, 1.5, "refrigerator")])
    with pytest.raises(AlconError, match="at least one"):
        wp.start(ros(corridor_cells()), [])
    with pytest.raises(AlconError, match="k_error must be one of uniform, gaussian"):
        wp.start(ros(corridor_cells()), FRIDGE, k_error="normal")  # type: ignore[arg-type]
    with pytest.raises(AlconError, match="anchored must be true or false, got 1"):
        wp.start(ros(corridor_cells()), FRIDGE, anchored=1)  # type: ignore[arg-type]
    with pytest.raises(AlconError, match="empty"):
        wp.start(RosMap(np.zeros((0, 4), np.int8), 0.1, (0.0, 0.0, 0.0)), FRIDGE)
    with pytest.raises(AlconError, match="call start"):  # nothing was started by the refusals
        wp.step(ros(corridor_cells()), ROBOT)
    wp.start(ros(corridor_cells()), [Candidate(4.5, 1.5, "refrigerator")], k_m=2.0)
    assert wp.step(ros(corridor_cells()), ROBOT).reason == "frontier"


def test_candidates_must_be_a_list_of_candidates_and_the_line_says_how() -> None:
    wp = WaypointPlanner("nf")
    cases = [
        ({"x": 4.5, "y": 1.5, "label": "refrigerator", "k_m": 1.0},
         "candidates must be a list of Candidate, got a dict: pass [Candidate(**it)]"),
        ("refrigerator", "candidates must be a list of Candidate, got a str: pass [Candidate(x, y, label, k_m), ...]"),
        ((c for c in FRIDGE), "candidates must be a list of Candidate, got a generator: pass [Candidate(x, y, label, k_m), ...]"),
        ([{"x": 4.5, "y": 1.5, "label": "refrigerator"}], "candidate 0 must be a Candidate, got dict: make it with Candidate(**it)"),
    ]
    for candidates, line in cases:
        with pytest.raises(AlconError) as err:
            wp.start(ros(corridor_cells()), candidates)  # type: ignore[arg-type]
        assert str(err.value) == line
    with pytest.raises(AlconError, match="read it with alcon.read_ros_map"):
        wp.start("prior.yaml", FRIDGE)
    wp.start(ros(corridor_cells()), FRIDGE[0])  # one Candidate alone is a list of one
    wp.start(ros(corridor_cells()), tuple(FRIDGE))


def test_yaws_of_at_most_two_pi_are_radians() -> None:
    wp = started()
    for yaw in (-2 * math.pi, 2 * math.pi, 5.0):
        wp.observe((2.05, 1.55, yaw))
    assert wp.step(ros(corridor_cells()), (2.05, 1.55, -2 * math.pi)).reason == "frontier"
    with pytest.raises(AlconError) as err:
        wp.observe((2.05, 1.55, 180.0))
    assert str(err.value) == "pose yaw 180 lies outside [-2π, 2π]: radians expected (a heading in degrees? multiply by π/180)"


def test_step_and_observe_before_start_are_refused() -> None:
    wp = WaypointPlanner("nf")
    with pytest.raises(AlconError, match="call start"):
        wp.step(ros(corridor_cells()), ROBOT)
    with pytest.raises(AlconError, match="call start"):
        wp.observe(ROBOT)


def test_unknown_planners_options_and_the_oracle_are_refused() -> None:
    with pytest.raises(AlconError, match="unknown planner 'zz'"):
        WaypointPlanner("zz")
    with pytest.raises(AlconError, match="ground truth"):
        WaypointPlanner("oracle")
    with pytest.raises(AlconError, match="unknown option 'resolution'"):
        WaypointPlanner("nf", resolution=0.05)
    with pytest.raises(AlconError, match="planning_resolution_m must be > 0"):
        WaypointPlanner("nf", planning_resolution_m=0.0)


def test_a_rotated_map_and_a_stamp_from_the_past_are_refused() -> None:
    wp = started()
    rotated = RosMap(ros(corridor_cells()).data, 0.1, (0.0, 0.0, 0.5))
    with pytest.raises(AlconError, match="rotated"):
        wp.step(rotated, ROBOT)
    wp.observe(ROBOT, stamp=5.0)
    with pytest.raises(AlconError, match="older"):
        wp.observe(ROBOT, stamp=4.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        wp.step(ros(corridor_cells()), ROBOT)


# ----------------------------------------------------------------------------------------- the simulator as a client


def api_row(config: RunConfig, episode: int, planner: str):
    spec = episode_spec(config, episode)
    assert spec is not None
    scene = scene_for(spec.workspace, config.furnish_seed, config.robot)
    sim = Simulation(scene, spec, config.episode, np.random.default_rng([spec.seed, spec.episode, 1]))
    wp = WaypointPlanner(planner, seed=(spec.seed, spec.episode, 2), warmup_decisions=config.episode.rf_decisions,
                         k_max_m=config.episode.k_max_m, robot=scene.robot)
    times = play_episode(sim, wp)
    return spec, episode_row(spec, wp.planner.name, sim, sim.distance_to_goal_m(), times, config.furnish_seed)


PROCEDURAL = RunConfig(("procedural:3",), seed=0, episode=EpisodeConfig(max_decisions=15))


@pytest.mark.parametrize("planner", ["rf", "nf", "alc", "alcon", "alcon+"])
def test_an_episode_through_the_module_is_the_benchmarks_episode(planner: str) -> None:
    if planner not in ("rf", "nf"):
        pytest.importorskip("torch")
        pytest.importorskip("sentence_transformers")
    for episode in (0, 1):
        spec, via_api = api_row(PROCEDURAL, episode, planner)
        direct = run_episode(PROCEDURAL, spec, planner)
        assert dataclasses.replace(via_api, decision_ms_median=0.0) == dataclasses.replace(direct, decision_ms_median=0.0)


# ----------------------------------------------------------------------------------------- the robot's radius


def gap_cells(wide_gap: bool = True) -> np.ndarray:
    """40 x 40 cells of 0.1 m: a room (rows 1..19), a wall 0.2 m thick (rows 20..21) with a 0.6 m
    gap (columns 6..11) and, unless closed, a 1.0 m one (columns 24..33); beyond it known floor
    (rows 22..25) and unknown space from row 26: the one frontier. The robot stands on (10, 9)."""
    cells = np.full((40, 40), UNKNOWN, np.uint8)
    cells[0, :] = OCCUPIED
    cells[:, 0] = OCCUPIED
    cells[:, 39] = OCCUPIED
    cells[1:20, 1:39] = FREE
    cells[20:22, 1:39] = OCCUPIED
    cells[20:22, 6:12] = FREE
    if wide_gap:
        cells[20:22, 24:34] = FREE
    cells[22:26, 1:39] = FREE
    return cells


def clearance_m(cells: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Distance (m) from each point to the nearest occupied cell centre (brute force)."""
    centres = (np.argwhere(cells == OCCUPIED)[:, ::-1] + 0.5) * 0.1
    return np.hypot(*(np.asarray(xy, float).reshape(-1, 1, 2) - centres[None]).transpose(2, 0, 1)).min(axis=1)


def gap_step(cells: np.ndarray, radius_m: float | None) -> tuple[WaypointPlanner, Waypoint]:
    options = {} if radius_m is None else {"robot": RobotModel(radius_m=radius_m)}
    wp = WaypointPlanner("nf", **options)
    m = ros(cells)
    wp.start(m, FRIDGE)
    return wp, wp.step(m, (0.95, 1.05, 0.0))


def wall_columns(path_xy: np.ndarray) -> set[int]:
    cells = np.floor(path_xy[:, ::-1] / 0.1 + 1e-9).astype(int)
    return set(cells[(cells[:, 0] >= 20) & (cells[:, 0] <= 21), 1].tolist())


@pytest.mark.parametrize(("radius_m", "crossing"), [(None, set(range(7, 11))), (0.35, set(range(27, 31)))])
def test_the_robots_radius_decides_which_gap_the_path_takes(radius_m: float | None, crossing: set[int]) -> None:
    # A centre keeps >= r from every wall cell centre. The 0.18 m robot (a 3 x 3 footprint) may use
    # columns 7..10 of the 0.6 m gap; there the 0.35 m robot has at most 0.3 m and must take the
    # 1.0 m gap, whose columns 27..30 lie >= 0.4 m from its sides. The goal, (25, 19), is the
    # frontier's; its nearest wall cell is (21, 19), 0.4 m away.
    wp, w = gap_step(gap_cells(), radius_m)
    assert wp.decision is not None and wp.decision.robot.radius_m == (0.18 if radius_m is None else radius_m)
    assert w.reason == "frontier" and (w.x, w.y) == pytest.approx((1.95, 2.55))
    path = wp.path_xy()
    assert wall_columns(path) and wall_columns(path) <= crossing
    r = wp.decision.robot.radius_m
    assert clearance_m(gap_cells(), np.array([w.x, w.y]))[0] == pytest.approx(0.4) and 0.4 >= r
    assert (clearance_m(gap_cells(), path) >= r - 1e-9).all()


def test_no_path_goes_through_a_gap_narrower_than_the_robot() -> None:
    closed = gap_cells(wide_gap=False)
    wp, w = gap_step(closed, 0.35)
    assert w == Waypoint(0.95, 1.05, None, "done") and len(wp.path_xy()) == 0  # nothing it can reach
    wp, w = gap_step(closed, None)
    assert w.reason == "frontier" and wall_columns(wp.path_xy()) <= set(range(7, 11))
    assert (clearance_m(closed, wp.path_xy()) >= 0.18).all()


@pytest.mark.parametrize("k_error", ["uniform", "gaussian"])
def test_the_planner_is_told_what_k_means(k_error: str) -> None:
    wp = WaypointPlanner("nf")
    wp.start(ros(corridor_cells()), FRIDGE, k_error=k_error)  # type: ignore[arg-type]
    wp.step(ros(corridor_cells()), ROBOT)
    assert wp.decision is not None and wp.decision.obs.prior.k_error == k_error


@pytest.mark.parametrize("anchored", [None, False, True])
def test_the_planner_is_told_whether_the_prior_is_anchored(anchored: bool | None) -> None:
    wp = WaypointPlanner("nf")
    wp.start(ros(corridor_cells()), FRIDGE, **({} if anchored is None else {"anchored": anchored}))
    wp.step(ros(corridor_cells()), ROBOT)
    assert wp.decision is not None and wp.decision.obs.prior.anchored is bool(anchored)
