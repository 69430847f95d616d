"""``alcon+`` (SPEC §12): negative information, the prior-consistency monitor, multi-PVP success.

Maps are 41 x 101 cells (row 0 = min y, 0.1 m cells). The *hall* is known and walled, rows 1..39
x cols 1..99, with a 3 x 3 landmark at each end, (19..21, 14..16) and (19..21, 84..86): the only
things within 1.6 m of the two candidate PVPs (20, 18) and (20, 82) that could be a landmark.
The robot stands at (20, 47), 2.9 m from the west PVP and 3.5 m from the east one.

The target label is ``bed``: its object-table footprint, 2.24 x 1.37 m (diagonal 2.63 m), has a
detection range of 3 x 2.63 m, capped at the 3.2 m FOV range. Without the per-episode
detectability factor (``FIXED``) one view from r detects it with p = 0.95 / (1 + exp((r - 3.2) / 0.3)).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from alcon.planners.belief import BeliefConfig, BeliefPlanner, best_views, landmark_detection_probability
from alcon.planners.geometric import NearestFrontier
from alcon.planning.decision import Decision
from alcon.sim.detection import DetectionConfig
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, TargetSpec
from alcon.sim.observation import Observation
from alcon.sim.prior import Prior
from alcon.sim.robot import RobotModel
from alcon.sim.scene import Scene
from alcon.sim.simulation import Simulation
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.workspace import Workspace, WorldObject

ROBOT = (20, 47)
WEST_PVP, EAST_PVP = (20, 18), (20, 82)
FIXED = RobotModel(detection=DetectionConfig(detectability_sigma=0.0))
"""The default robot without the per-episode detectability factor: one logistic per size."""


def hall(east_open: bool = False) -> np.ndarray:
    """The hall; with ``east_open`` everything east of col 59 is unknown (a frontier at col 59)."""
    cells = np.full((41, 101), OCCUPIED, dtype=np.uint8)
    cells[1:40, 1:100] = FREE
    cells[19:22, 14:17] = OCCUPIED
    cells[19:22, 84:87] = OCCUPIED
    if east_open:
        cells[:, 60:] = UNKNOWN
    return cells


def xy(cell: tuple[int, int]) -> tuple[float, float]:
    return ((cell[1] + 0.5) * 0.1, (cell[0] + 0.5) * 0.1)


def seen_west_of(col: int, from_m: float = 1.0) -> np.ndarray:
    """View distances: everything west of ``col`` seen from ``from_m``, the rest from the sensor's
    3.2 m range (a landmark there may have gone unnoticed: for ``FIXED``, with probability 0.525)."""
    view_m = np.full((41, 101), 3.2)
    view_m[:, :col] = from_m
    return view_m


def decision(cells: np.ndarray, centres: list[tuple[int, int]], view_m: np.ndarray | None = None) -> Decision:
    grid = Grid.from_cells(cells)
    prior = Prior(grid, tuple(xy(c) for c in centres), (1.0,) * len(centres))
    rows, cols = cells.shape
    seen = seen_west_of(0) if view_m is None else view_m
    obs = Observation(grid, (slice(0, rows), slice(0, cols)), ROBOT, xy(ROBOT), 0.0, (), ("bed",) * len(centres), prior, 5,
                      np.array([ROBOT]), seen)
    return Decision(obs, RobotModel())


def plan(
    cells: np.ndarray, centres: list[tuple[int, int]], view_m: np.ndarray | None = None,
    config: BeliefConfig = BeliefConfig(), robot: RobotModel = FIXED,
) -> BeliefPlanner:
    d = decision(cells, centres, view_m)
    planner = BeliefPlanner(NearestFrontier(), config=config, robot=robot)
    planner.reset(d.obs, np.random.default_rng(0))
    planner.last = planner.plan(d)  # type: ignore[attr-defined]
    return planner


def belief_at(planner: BeliefPlanner, cell: tuple[int, int]) -> float:
    assert planner.belief is not None
    return float(planner.belief[cell[0] - planner.belief_offset[0], cell[1] - planner.belief_offset[1]])


def test_an_unexplored_hall_sends_the_robot_to_the_nearer_pvp_facing_its_table() -> None:
    p = plan(hall(), [WEST_PVP, EAST_PVP])
    goal = p.last.cell
    # Within 1.6 m of the west table, looking at it.
    assert math.hypot(goal[0] - 20, goal[1] - 15) <= 16 and goal[1] < 47
    # The table is the only landmark within 1.6 m of the goal, so the view is centred on it.
    look = p.last.subgoal.look_at_xy
    x, y = xy(goal)
    assert look is not None
    assert math.atan2(look[1] - y, look[0] - x) == pytest.approx(math.atan2(2.05 - y, 1.55 - x), abs=math.radians(3))


def test_a_view_takes_in_the_most_landmark_mass_one_40_degree_cone_holds() -> None:
    # From (0, 0): mass 1 due east (0°), 2 due north (90°), 1.5 due south, 5 out of the 1.6 m reach.
    landmarks = np.array([[0, 5], [5, 0], [-3, 0], [0, -30]])
    gain, look = best_views(np.array([[0, 0]]), landmarks, np.array([1.0, 2.0, 1.5, 5.0]), 16, 40.0)
    assert gain[0] == 2.0 and look[0] == pytest.approx(math.pi / 2, abs=1e-9)
    # North (90°, mass 3) and 29° further on (atan2(9, -5) = 119.05°, mass 1) fit one view, worth
    # more than east's 3.5; it looks between them (104.52°), not at their weighted mean (97.3°),
    # so that both are within its 20° half-angle.
    landmarks = np.array([[10, 0], [9, -5], [0, 8]])
    gain, look = best_views(np.array([[0, 0]]), landmarks, np.array([3.0, 1.0, 3.5]), 16, 40.0)
    assert gain[0] == 4.0
    assert math.degrees(look[0]) == pytest.approx((90 + math.degrees(math.atan2(9, -5))) / 2)


def test_unnoticed_chance_falls_with_the_view_distance() -> None:
    planner = BeliefPlanner(NearestFrontier(), robot=FIXED)
    planner.reset(decision(hall(), [WEST_PVP]).obs, np.random.default_rng(0))
    miss = planner.miss_probability(np.array([0.5, 1.6, 1.7, 2.4, 3.2, np.inf]))
    # 0 within recognition; 1 - 0.95 / (1 + exp((r - 3.2) / 0.3)) beyond: at 1.7 m
    # 1 - 0.95 / (1 + e^-5) = 0.056358, at 2.4 m 1 - 0.95 / (1 + e^-2.667) = 0.111721, at 3.2 m
    # 1 - 0.475; 1 if never seen.
    assert miss == pytest.approx([0.0, 0.0, 0.056358, 0.111721, 0.525, 1.0], abs=1e-6)
    # The recognition radius is the robot model's: at 1 m, a view from 1.3 m is no longer certain
    # (1 - 0.95 / (1 + e^-6.333) = 0.051684).
    near = BeliefPlanner(NearestFrontier(), robot=replace(FIXED, recognition_radius_m=1.0))
    near.reset(decision(hall(), [WEST_PVP]).obs, np.random.default_rng(0))
    assert near.miss_probability(np.array([0.9, 1.3])) == pytest.approx([0.0, 0.051684], abs=1e-6)


def test_detection_of_a_landmark_is_the_detection_models() -> None:
    # Without the detectability factor: one logistic per footprint. A garbage can (0.45 x 0.37 m,
    # diagonal 0.58258 m) has range 1.74774 m: p(3.2 m) = 0.95 / (1 + exp(4.84086)) = 0.007446.
    # Two candidates: the mean of their landmarks', (0.475 + 0.007446) / 2.
    assert landmark_detection_probability(FIXED, ["bed"], 3.2) == pytest.approx(0.475)
    assert landmark_detection_probability(FIXED, ["garbage can"], 3.2) == pytest.approx(0.007446, abs=1e-6)
    assert landmark_detection_probability(FIXED, ["bed", "garbage can"], 3.2) == pytest.approx(0.241223, abs=1e-6)
    # A label the table lacks: the mean over every table footprint, clipped to [0.8, 3.2] m of range.
    from alcon.world.object_table import load_object_table

    ranges = np.array([min(max(3.0 * math.hypot(*t.size_xy_m), 0.8), 3.2) for t in load_object_table()])
    mean = float(np.mean(0.95 / (1.0 + np.exp((2.0 - ranges) / 0.3))))
    assert landmark_detection_probability(FIXED, ["closet"], 2.0) == pytest.approx(mean)
    # With the default factor (log-normal, sigma 0.3): its mean, here against 400k draws of
    # p = 0.95 / (1 + exp((2.4 - min(3.2 f, 3.2)) / 0.3)) for the bed (Monte Carlo error 3e-4).
    f = np.exp(0.3 * np.random.default_rng(5).standard_normal(400_000))
    expected = float(np.mean(0.95 / (1.0 + np.exp((2.4 - np.minimum(3.2 * f, 3.2)) / 0.3))))
    assert landmark_detection_probability(RobotModel(), ["bed"], 2.4) == pytest.approx(expected, abs=2e-3)


def test_negative_information_moves_the_subgoal_away_from_a_seen_region() -> None:
    # Having looked at the whole west half from close by without recognising the target sends
    # the robot east, although the west PVP is nearer ...
    assert plan(hall(), [WEST_PVP, EAST_PVP], seen_west_of(50)).last.cell[1] > 60
    # ... because the west PVP keeps 1 - 0.99 = 1% of its weight (its landmark, the only possible
    # one within 1.6 m, was seen from 1 m), the east one 1 - 0.99 * (1 - 0.525) = 52.975%
    # (its landmark seen from 3.2 m only).
    p = plan(hall(), [WEST_PVP, EAST_PVP], seen_west_of(50))
    assert belief_at(p, WEST_PVP) == pytest.approx(0.01) and belief_at(p, EAST_PVP) == pytest.approx(0.52975)


def test_no_pvp_on_or_next_to_an_obstacle_nor_inside_a_closed_pocket() -> None:
    # A pillar 0.7 m square, seen only from outside: its 0.5 m unknown core (rows 6..10, cols
    # 39..43) touches no known free cell.
    cells = hall()
    cells[5:12, 38:45] = OCCUPIED
    cells[6:11, 39:44] = UNKNOWN
    p = plan(cells, [(8, 48)])
    # The core's centre (0.3 m from any obstacle) is out as a closed pocket; the pillar's face
    # and a cell 0.1 m from it (within the 0.18 m robot radius) are out as blocked; 0.2 m away
    # is a possible PVP.
    assert [belief_at(p, (8, col)) for col in (41, 44, 45)] == [0.0, 0.0, 0.0]
    assert belief_at(p, (8, 46)) > 0.0


def test_the_monitor_fires_on_a_wrong_prior_and_not_on_a_right_one() -> None:
    # Wrong: the predicted PVP is next to the west table, which the robot has looked at from
    # close by. Right: it lies in the unexplored space east of the frontier.
    assert plan(hall(east_open=True), [WEST_PVP], seen_west_of(60)).prior_failed
    assert not plan(hall(east_open=True), [(20, 80)], seen_west_of(60)).prior_failed
    # Mapped but only seen from afar, the table is not evidence enough.
    assert not plan(hall(east_open=True), [WEST_PVP]).prior_failed
    assert not plan(hall(east_open=True), [WEST_PVP], seen_west_of(60, from_m=2.4)).prior_failed


def test_after_a_failed_prior_the_fallback_plans() -> None:
    planner = plan(hall(east_open=True), [WEST_PVP], seen_west_of(60))
    d = decision(hall(east_open=True), [WEST_PVP], seen_west_of(60))
    got, want = planner.plan(d), NearestFrontier().choose(d)
    assert want.subgoal is not None and (got.subgoal, got.reason) == (want.subgoal, "recovery")


def test_multi_pvp_success_counts_any_candidate() -> None:
    # Two vases; the robot stands 1 m from the second and looks at it.
    cells = np.full((30, 60), FREE, dtype=np.uint8)
    cells[[0, -1], :] = OCCUPIED
    cells[:, [0, -1]] = OCCUPIED
    cells[14:16, 9:11] = OCCUPIED
    cells[14:16, 49:51] = OCCUPIED
    vases = (WorldObject(0, "vase", (1.0, 1.5), (0.2, 0.2)), WorldObject(1, "vase", (5.0, 1.5), (0.2, 0.2)))
    scene = Scene(Workspace("two vases", Grid.from_cells(cells), objects=vases))

    def target(i: int, pvp: tuple[int, int]) -> TargetSpec:
        return TargetSpec(i, "vase", vases[i].center_xy, vases[i].size_xy, pvp, xy(pvp), 1.0, xy(pvp), 0.0, False)

    start = (15, 40)
    spec = EpisodeSpec(0, 0, "two vases", start, xy(start), 0.0, (target(0, (15, 20)), target(1, (15, 40))), 0.0)
    sim = Simulation(scene, spec, EpisodeConfig(n_targets=2), np.random.default_rng(0))
    sim.observe()
    assert sim.success
    # Facing away, the same spot sees nothing: success needs the target in view.
    away = Simulation(scene, spec, EpisodeConfig(n_targets=2), np.random.default_rng(0))
    away.yaw_rad = math.pi
    away.observe()
    assert not away.success


def test_closed_pockets_match_a_whole_map_labelling() -> None:
    """The window-local search finds the same wall-interior pockets as labelling the whole map."""
    from scipy import ndimage

    from alcon.planners.belief import _closed_pockets
    from alcon.world.grid import FREE, OCCUPIED, UNKNOWN
    from alcon.world.traversability import dilate_square

    # Hand-made: a 3 x 3 unknown pocket inside a wall block (closed) and unknown beyond (open).
    cells = np.full((7, 9), FREE, np.uint8)
    cells[1:6, 1:6] = OCCUPIED
    cells[2:5, 2:5] = UNKNOWN
    cells[:, 7:] = UNKNOWN
    closed = _closed_pockets(cells, FREE, UNKNOWN, 0, 7, 0, 9)
    assert np.argwhere(closed).tolist() == [[r, c] for r in range(2, 5) for c in range(2, 5)]
    rng = np.random.default_rng(0)
    codes = np.array([FREE, OCCUPIED, UNKNOWN], np.uint8)
    for _ in range(100):
        h, w = (int(v) for v in rng.integers(1, 25, 2))
        cells = codes[rng.choice(3, size=(h, w), p=rng.dirichlet([1, 1, 1]))]
        unknown = cells == UNKNOWN
        edge = unknown & dilate_square(cells == FREE, 1)
        pockets, n = ndimage.label(unknown)
        is_open = np.zeros(n + 1, bool)
        is_open[np.concatenate([pockets[edge], pockets[0], pockets[-1], pockets[:, 0], pockets[:, -1]])] = True
        is_open[0] = True
        r0, r1 = sorted(int(v) for v in rng.integers(0, h + 1, 2))
        c0, c1 = sorted(int(v) for v in rng.integers(0, w + 1, 2))
        assert np.array_equal(_closed_pockets(cells, FREE, UNKNOWN, r0, r1, c0, c1), ~is_open[pockets][r0:r1, c0:c1])


def test_disk_convolution_is_scipys_fftconvolve_bit_for_bit() -> None:
    from scipy import signal

    from alcon.planners.belief import _conv, _disk

    rng = np.random.default_rng(2)
    for shape in [(5, 7), (40, 33), (97, 120)]:
        a = rng.random(shape)
        want = np.maximum(signal.fftconvolve(a, _disk(16.0), mode="same"), 0.0)
        assert np.array_equal(_conv(a, 16.0), want)
    # A single 1 spreads into the disk: 5 cells for radius 1 (the cross), exactly 1 each.
    one = np.zeros((5, 5))
    one[2, 2] = 1.0
    assert _disk(1.0).tolist() == [[0, 1, 0], [1, 1, 1], [0, 1, 0]]
    assert np.allclose(_conv(one, 1.0)[1:4, 1:4], _disk(1.0), atol=1e-12)
    assert np.allclose(_conv(one, 1.0).sum(), 5.0)


def test_belief_value_is_the_array_expression_bit_for_bit() -> None:
    from alcon.planners.belief import belief_value

    # By hand: one goal at (0, 0), cost 1 m; hypotheses of mass 2 at 3 and 4 cells (0.1 m) away:
    # 2 / (1 + 0.3) + 2 / (1 + 0.4) (summed in that order: fewer than 8 terms).
    value = belief_value(np.array([[0, 0]]), np.array([[3.0, 0.0], [0.0, 4.0]]), np.array([2.0, 2.0]), np.array([1.0]), 0.1)
    assert value.tolist() == [2.0 / (1.0 + 0.30000000000000004) + 2.0 / (1.0 + 0.4)]
    # Every block size of numpy's pairwise sum (below 8, up to 128, split in halves beyond).
    rng = np.random.default_rng(5)
    for n_hyp in (1, 7, 8, 9, 127, 128, 129, 1000, 8193, 20001):
        goals = rng.integers(0, 400, (50, 2))
        centres = rng.integers(0, 800, (n_hyp, 2)) + 0.5
        mass, cost_m = rng.random(n_hyp), rng.random(50) * 20 + 1
        dr = goals[:, None, 0] - centres[None, :, 0]
        dc = goals[:, None, 1] - centres[None, :, 1]
        want = (mass[None, :] / (cost_m[:, None] + np.sqrt(dr * dr + dc * dc) * 0.1)).sum(axis=1)
        assert np.array_equal(belief_value(goals, centres, mass, cost_m, 0.1), want)


@pytest.mark.parametrize("k_error", ["uniform", "gaussian"])
def test_a_covariance_k_weighs_the_disk_by_its_gaussian_only_where_asked(k_error: str) -> None:
    # One PVP 2 m from every wall and 2.9 m from the west table, K = 1 m: no landmark holder within
    # the recognition radius of the cells below, so only the prior's shape tells them apart.
    centre, half_k_east, beyond_k = (20, 50), (20, 55), (20, 61)
    d = decision(hall(), [centre])
    d.obs = replace(d.obs, prior=Prior(d.obs.prior.grid, d.obs.prior.predictions_xy, (1.0,), k_error))  # type: ignore[arg-type]
    ratios = {}
    for gaussian_k in (False, True):
        p = BeliefPlanner(NearestFrontier(), config=BeliefConfig(gaussian_k=gaussian_k), robot=FIXED)
        p.reset(d.obs, np.random.default_rng(0))
        p.update_belief(d)
        assert belief_at(p, centre) > 0 and belief_at(p, beyond_k) == 0.0
        ratios[gaussian_k] = belief_at(p, half_k_east) / belief_at(p, centre)
    assert ratios[False] == pytest.approx(1.0)
    # exp(-5.991 / 2 * 0.5**2) = 0.47290 where K is a 95% radius; the disk stays uniform otherwise.
    assert ratios[True] == pytest.approx(0.47290 if k_error == "gaussian" else 1.0, abs=1e-5)
