"""The geometric planners ``rf``, ``nf``, ``oracle`` and ``oracle-map`` on hand-drawn maps (SPEC §7).

The map (11 x 41 cells, row 0 = min y) is a known corridor, rows 1..9 x cols 2..31, walled at
rows 0 and 10. Two frontiers lead out of it:

* west: col 2, rows 3..7 (5 cells, 0.5 m), through a gap in the west wall; subgoal (5, 2);
* east: col 31, rows 1..9 (9 cells, 0.9 m), the open end; subgoal (5, 31).

A closed pocket (rows 3..7, cols 36..38) is known but unreachable: its frontier must never be
chosen. The robot stands on row 5, so both geodesic distances are straight runs along row 5.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.planners.geometric import NearestFrontier, NearestFrontierConfig, Oracle, OracleMap, OracleUndrifted, RandomFrontier
from alcon.planners.registry import make_planner
from alcon.planning.decision import Decision, Subgoal
from alcon.planning.frontiers import FrontierCluster
from alcon.sim.detection import Detection
from alcon.sim.episodes import EpisodeSpec, TargetSpec
from alcon.sim.observation import Observation
from alcon.sim.prior import Prior
from alcon.sim.robot import RobotModel
from alcon.world.geodesic import GridGraph
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.traversability import main_component, traversable_mask

WEST_GOAL = (5, 2)
EAST_GOAL = (5, 31)


def corridor_cells() -> np.ndarray:
    cells = np.full((11, 41), UNKNOWN, dtype=np.uint8)
    cells[0, 1:32] = OCCUPIED
    cells[10, 1:32] = OCCUPIED
    cells[[1, 2, 8, 9], 1] = OCCUPIED
    cells[1:10, 2:32] = FREE
    cells[3:8, 36:39] = FREE  # the unreachable pocket
    return cells


def observation(
    cells: np.ndarray,
    robot: tuple[int, int],
    detections: tuple[Detection, ...] = (),
    labels: tuple[str, ...] = ("mug",),
    window: tuple[slice, slice] | None = None,
) -> Observation:
    grid = Grid.from_cells(cells)
    xy = grid.cell_to_world(robot)
    prior = Prior(grid, ((0.0, 0.0),), (1.0,))
    return Observation(
        internal=grid,
        window=window or (slice(0, cells.shape[0]), slice(0, cells.shape[1])),
        cell=robot,
        world_xy=(float(xy[0]), float(xy[1])),
        yaw_rad=0.0,
        detections=detections,
        target_labels=labels,
        prior=prior,
        decision=7,
        visited_cells=np.array([robot]),
        view_distance_m=np.full(grid.shape, np.inf),
    )


def truth(pvp: tuple[int, int], box_xy: tuple[float, float] = (2.0, 0.3), box_size: tuple[float, float] = (0.2, 0.2)) -> EpisodeSpec:
    pvp_xy = ((pvp[1] + 0.5) * 0.1, (pvp[0] + 0.5) * 0.1)
    t = TargetSpec(0, "mug", box_xy, box_size, pvp, pvp_xy, 0.0, pvp_xy, 0.0, False)
    return EpisodeSpec(0, 0, "hand", (5, 16), (1.65, 0.55), 0.0, (t,), 1.0)


def decision_at(robot: tuple[int, int], **kw) -> Decision:
    return Decision(observation(corridor_cells(), robot, **kw), RobotModel())


def test_the_hand_drawn_map_has_the_two_frontiers() -> None:
    d = decision_at((5, 16))
    got = {tuple(f.goal): (round(f.size_m, 9), round(f.distance_m, 9)) for f in d.frontiers}
    assert got == {WEST_GOAL: (0.5, 1.4), EAST_GOAL: (0.9, 1.5)}
    assert np.isinf(d.distance_m([[5, 37]]))[0]  # the pocket


@pytest.mark.parametrize(
    ("robot", "expected"),
    [
        # robot (5, 16): cost west 3*1.4 - 0.5 = 3.7, east 3*1.5 - 0.9 = 3.6 -> east, the farther one
        ((5, 16), EAST_GOAL),
        # robot (5, 15): west 3*1.3 - 0.5 = 3.4, east 3*1.6 - 0.9 = 3.9 -> west, the smaller one
        ((5, 15), WEST_GOAL),
    ],
)
def test_nf_picks_the_min_cost_cluster(robot: tuple[int, int], expected: tuple[int, int]) -> None:
    d = decision_at(robot)
    nf = NearestFrontier()
    nf.reset(d.obs, np.random.default_rng(0))
    goal = nf.plan(d).subgoal
    assert goal == Subgoal(expected)


def test_nf_cost_weights_are_configurable() -> None:
    # Distance only (gain 0): the nearer west frontier at (5, 16); size only: the larger east one.
    d = decision_at((5, 16))
    near = NearestFrontier(NearestFrontierConfig(potential_scale=1.0, gain_scale=0.0))
    big = NearestFrontier(NearestFrontierConfig(potential_scale=0.0, gain_scale=1.0))
    for p in (near, big):
        p.reset(d.obs, np.random.default_rng(0))
    assert near.plan(d).subgoal == Subgoal(WEST_GOAL)
    assert big.plan(Decision(observation(corridor_cells(), (5, 10)), RobotModel())).subgoal == Subgoal(EAST_GOAL)


class _FakeDecision:
    """Only what ``NearestFrontier.choose`` reads: the clusters."""

    def __init__(self, frontiers: list[FrontierCluster]):
        self.frontiers = frontiers


def cluster(goal: tuple[int, int], size_m: float, distance_m: float) -> FrontierCluster:
    return FrontierCluster(np.array([goal]), np.array(goal, float), size_m, np.array(goal), distance_m)


def test_nf_cost_on_given_clusters() -> None:
    # Costs 3*2.0 - 0.5 = 5.5, 3*2.1 - 1.0 = 5.3, 3*5.0 - 3.0 = 12.0, 3*1.0 - 0.2 = 2.8.
    nf = NearestFrontier()
    clusters = [cluster((1, 1), 0.5, 2.0), cluster((2, 2), 1.0, 2.1), cluster((3, 3), 3.0, 5.0)]
    assert nf.choose(_FakeDecision(clusters)).subgoal == Subgoal((2, 2))  # type: ignore[arg-type]
    assert nf.choose(_FakeDecision(clusters + [cluster((4, 4), 0.2, 1.0)])).subgoal == Subgoal((4, 4))  # type: ignore[arg-type]
    assert nf.choose(_FakeDecision([])).subgoal is None  # type: ignore[arg-type]


def test_rf_picks_reachable_clusters_uniformly_and_deterministically() -> None:
    d = decision_at((5, 16))
    picks = []
    for seed in range(200):
        rf = RandomFrontier()
        rf.reset(d.obs, np.random.default_rng(seed))
        picks.append(rf.plan(d).cell)
    assert set(picks) == {WEST_GOAL, EAST_GOAL}
    share = picks.count(WEST_GOAL) / len(picks)
    assert abs(share - 0.5) < 4 * math.sqrt(0.25 / len(picks))
    again = []
    for seed in range(200):
        rf = RandomFrontier()
        rf.reset(d.obs, np.random.default_rng(seed))
        again.append(rf.plan(d).cell)
    assert again == picks


def test_rf_sequence_follows_its_rng() -> None:
    d = decision_at((5, 16))
    rf = RandomFrontier()
    rf.reset(d.obs, np.random.default_rng(3))
    seq = [rf.plan(d).cell for _ in range(20)]
    rng = np.random.default_rng(3)
    goals = [f.goal for f in d.frontiers]
    assert seq == [tuple(int(v) for v in goals[int(rng.integers(2))]) for _ in range(20)]


def test_blacklisted_frontiers_are_skipped() -> None:
    d = Decision(observation(corridor_cells(), (5, 16)), RobotModel(), blacklist=[(6, 30)])  # within 2 cells of the east frontier
    assert [tuple(f.goal) for f in d.frontiers] == [WEST_GOAL]
    nf = NearestFrontier()
    nf.reset(d.obs, np.random.default_rng(0))
    assert nf.plan(d).subgoal == Subgoal(WEST_GOAL)


def test_no_frontier_no_subgoal() -> None:
    cells = np.full((9, 9), OCCUPIED, dtype=np.uint8)
    cells[1:8, 1:8] = FREE
    d = Decision(observation(cells, (4, 4)), RobotModel())
    assert d.frontiers == []
    for planner in (RandomFrontier(), NearestFrontier()):
        planner.reset(d.obs, np.random.default_rng(0))
        assert planner.plan(d).subgoal is None


def test_window_restricts_the_work_and_keeps_global_cells() -> None:
    d = Decision(observation(corridor_cells(), (5, 16), window=(slice(0, 11), slice(0, 34))), RobotModel())
    assert {tuple(f.goal) for f in d.frontiers} == {WEST_GOAL, EAST_GOAL}
    path = d.path_to(EAST_GOAL)
    assert tuple(path[0]) == (5, 16) and tuple(path[-1]) == EAST_GOAL and len(path) == 16


def test_oracle_goes_straight_to_a_reachable_pvp() -> None:
    d = decision_at((5, 16))
    oracle = Oracle(truth((7, 20), box_xy=(2.05, 0.3)))
    oracle.reset(d.obs, np.random.default_rng(0))
    choice = oracle.plan(d)
    goal = choice.subgoal
    # The PVP (7, 20) is x 2.05, y 0.75: the box (x 1.95..2.15, y 0.2..0.4) is nearest at (2.05, 0.4).
    assert goal is not None and choice.reason == "approach target"
    assert goal.cell == (7, 20)
    assert goal.look_at_xy == pytest.approx((2.05, 0.4))


@pytest.mark.parametrize(
    ("pvp", "expected"),
    [
        # East of the map: west 1.4 + 3.7 = 5.1, east 1.5 + 0.8 = 2.3 -> east
        ((5, 39), EAST_GOAL),
        # West of the map: west 1.4 + 0.2 = 1.6, east 1.5 + 3.1 = 4.6 -> west (nf would go east)
        ((5, 0), WEST_GOAL),
        # In the unreachable pocket: east 1.5 + 0.6 = 2.1
        ((5, 37), EAST_GOAL),
    ],
)
def test_oracle_explores_toward_an_unreachable_pvp(pvp: tuple[int, int], expected: tuple[int, int]) -> None:
    d = decision_at((5, 16))
    oracle = Oracle(truth(pvp))
    oracle.reset(d.obs, np.random.default_rng(0))
    assert oracle.plan(d).subgoal == Subgoal(expected)


def test_the_registry_builds_the_oracle_only_with_the_truth() -> None:
    with pytest.raises(AlconError, match="truth"):
        make_planner("oracle")
    oracle = make_planner("oracle", truth=truth((5, 39)))
    d = decision_at((5, 16))
    oracle.reset(d.obs, np.random.default_rng(0))
    assert oracle.plan(d).subgoal == Subgoal(EAST_GOAL)


def mug(x: float, y: float, label: str = "mug") -> Detection:
    return Detection(label, (x, y), (0.2, 0.2), "object", 4, 0)


def test_detected_target_label_is_approached_by_nf_but_not_rf() -> None:
    # The mug's box is x 2.48..2.68, y 0.47..0.67. Cells within 1.2 m of it have x >= 1.28 m,
    # i.e. column >= 13 (centre 1.35 m). From the robot (5, 10) the nearest is (5, 13), 0.3 m
    # away ((4, 13) and (6, 13) are 0.2 + 0.1 sqrt2 m away).
    d = decision_at((5, 10), detections=(mug(2.58, 0.57),))
    nf = NearestFrontier()
    nf.reset(d.obs, np.random.default_rng(0))
    goal = nf.plan(d).subgoal
    assert goal is not None and goal.cell == (5, 13)
    assert goal.look_at_xy == pytest.approx((2.48, 0.55))
    rf = RandomFrontier()
    rf.reset(d.obs, np.random.default_rng(0))
    assert rf.plan(d).cell in (WEST_GOAL, EAST_GOAL)
    # Another label is no cue: nf explores (west 3*0.8 - 0.5 = 1.9 < east 3*2.1 - 0.9 = 5.4).
    other = decision_at((5, 10), detections=(mug(2.58, 0.57, label="cup"),))
    nf.reset(other.obs, np.random.default_rng(0))
    assert nf.plan(other).subgoal == Subgoal(WEST_GOAL)


# oracle-map on a hand-made case. The true map (11 x 41 cells) is a room walled all round, split
# by a wall at col 20, rows 1..5; the way round is through rows 7..8 (rows 6 and 9 are within the
# 0.18 m radius of the wall's end and of the south wall). The robot stands at (3, 10), the PVP is
# (3, 30). The true shortest path goes down to the gap and back up: from (3, 10) to (7, 20) is
# 4 diagonal and 6 straight steps, and the same again to (3, 30): (12 + 8√2) cells = 2.3314 m.

TRUE_PATH_M = (12 + 8 * math.sqrt(2)) * 0.1


def split_room() -> np.ndarray:
    cells = np.full((11, 41), FREE, dtype=np.uint8)
    cells[[0, 10], :] = OCCUPIED
    cells[:, [0, 40]] = OCCUPIED
    cells[1:6, 20] = OCCUPIED
    return cells


def seen_up_to(cells: np.ndarray, last_col: int) -> np.ndarray:
    """The internal map when everything up to ``last_col`` has been seen."""
    internal = np.full(cells.shape, UNKNOWN, dtype=np.uint8)
    internal[:, : last_col + 1] = cells[:, : last_col + 1]
    return internal


def oracle_map() -> OracleMap:
    world = Grid.from_cells(split_room())
    graph = GridGraph.build(main_component(traversable_mask(world)), 0.1)
    return OracleMap(truth((3, 30), box_xy=(3.05, 0.75), box_size=(0.3, 0.3)), world, graph)


def on_a_true_shortest_path(cell: tuple[int, int]) -> bool:
    world = Grid.from_cells(split_room())
    graph = GridGraph.build(main_component(traversable_mask(world)), 0.1)
    via = graph.field(np.array([(3, 10)])).distance_m[cell] + graph.field(np.array([(3, 30)])).distance_m[cell]
    return bool(np.isclose(via, TRUE_PATH_M))


def test_oracle_map_drives_the_true_path_as_far_as_the_internal_map_knows_it() -> None:
    planner = oracle_map()
    d = Decision(observation(seen_up_to(split_room(), 24), (3, 10), labels=("mug",)), RobotModel())
    planner.reset(d.obs, np.random.default_rng(0))
    choice = planner.plan(d)
    assert choice.reason == "approach target" and choice.cell is not None
    r, c = choice.cell
    # the farthest seen cell of the true path: col 24, on a true shortest path, reached just as short
    assert c == 24 and on_a_true_shortest_path((r, c))
    world = Grid.from_cells(split_room())
    graph = GridGraph.build(main_component(traversable_mask(world)), 0.1)
    assert d.distance_m([(r, c)])[0] == pytest.approx(graph.field(np.array([(3, 10)])).distance_m[r, c])
    # on arrival it faces the path 1 m (10 cells) further on, east of col 24
    assert choice.subgoal is not None and choice.subgoal.look_at_xy is not None and choice.subgoal.look_at_xy[0] > 2.45


def test_oracle_map_goes_to_the_pvp_when_the_map_is_known() -> None:
    planner = oracle_map()
    d = Decision(observation(split_room(), (3, 10), labels=("mug",)), RobotModel())
    planner.reset(d.obs, np.random.default_rng(0))
    goal = planner.plan(d).subgoal
    # the PVP (3, 30), facing the landmark box x 2.9..3.2, y 0.6..0.9: its point nearest (3.05, 0.35)
    assert goal is not None and goal.cell == (3, 30) and goal.look_at_xy == pytest.approx((3.05, 0.6))
    path = d.path_to(goal.cell)
    steps = np.hypot(*np.diff(path, axis=0).T).sum() * 0.1
    assert steps == pytest.approx(TRUE_PATH_M)  # nf's straight line east would meet the wall


def test_oracle_map_ignores_other_instances_of_the_label() -> None:
    planner = oracle_map()
    d = Decision(observation(split_room(), (3, 10), detections=(mug(1.55, 0.75),), labels=("mug",)), RobotModel())
    planner.reset(d.obs, np.random.default_rng(0))
    assert planner.plan(d).cell == (3, 30)


def test_oracle_map_refuses_a_true_map_that_is_not_the_robots() -> None:
    internal = seen_up_to(split_room(), 24)
    internal[8, 5] = OCCUPIED  # a chair the planner's true map does not have (another furnishing)
    planner = oracle_map()
    with pytest.raises(AlconError, match="furnish seed"):
        planner.reset(observation(internal, (3, 10)), np.random.default_rng(0))


def test_the_registry_builds_oracle_map_only_with_the_truth() -> None:
    with pytest.raises(AlconError, match="truth"):
        make_planner("oracle-map")


def two_doors(north_open: bool = True) -> np.ndarray:
    """A room split by a wall at col 20 (rows 5-9) with a north door (rows 1-4) and a south one
    (rows 10-13); ``north_open=False`` closes the north door, as a changed world may."""
    cells = np.full((15, 41), FREE, dtype=np.uint8)
    cells[[0, 14], :] = OCCUPIED
    cells[:, [0, 40]] = OCCUPIED
    cells[5:10, 20] = OCCUPIED
    if not north_open:
        cells[1:5, 20] = OCCUPIED
    return cells


def undrifted_and_now() -> tuple[OracleUndrifted, OracleMap]:
    spec = truth((3, 30), box_xy=(3.05, 0.15), box_size=(0.3, 0.1))
    now = Grid.from_cells(two_doors(north_open=False))
    oracle_now = OracleMap(spec, now, GridGraph.build(main_component(traversable_mask(now)), 0.1))
    return OracleUndrifted(spec, Grid.from_cells(two_doors()), RobotModel().radius_m), oracle_now


def test_oracle_undrifted_takes_the_door_the_prior_shows_until_it_sees_it_closed() -> None:
    undrifted, oracle_now = undrifted_and_now()
    # Seen up to col 15: the closed north door is not in view, so the world then leads north.
    d = Decision(observation(seen_up_to(two_doors(north_open=False), 15), (3, 10)), RobotModel())
    undrifted.reset(d.obs, np.random.default_rng(0))
    oracle_now.reset(d.obs, np.random.default_rng(0))
    north, south = undrifted.plan(d).cell, oracle_now.plan(d).cell
    assert north is not None and south is not None
    assert north[1] == 15 and north[0] <= 4  # the farthest seen cell of the way through the north door
    assert south[0] >= 6  # oracle-map knows the door is shut: south
    # Once the internal map holds the closed door, the way is the true one, oracle-map's.
    seen = Decision(observation(two_doors(north_open=False), (3, 10)), RobotModel())
    assert undrifted.plan(seen).subgoal == oracle_now.plan(seen).subgoal


def test_the_registry_builds_oracle_undrifted_only_with_the_truth() -> None:
    with pytest.raises(AlconError, match="truth"):
        make_planner("oracle-undrifted")


def test_oracle_undrifted_plays_oracle_maps_rows_in_an_unchanged_world() -> None:
    from alcon.eval.runner import RunConfig, episode_spec, run_episode

    run = RunConfig(("procedural:0",), seed=3)
    for episode in (1, 2):
        spec = episode_spec(run, episode)
        assert spec is not None
        undrifted, oracle_map = (run_episode(run, spec, p) for p in ("oracle-undrifted", "oracle-map"))
        assert (undrifted.path_m, undrifted.decisions, undrifted.success) == (oracle_map.path_m, oracle_map.decisions, 1)
