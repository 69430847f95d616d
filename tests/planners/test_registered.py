"""``alcon+reg`` (:mod:`alcon.planners.registered`) on hand-made maps (0.1 m cells, row 0 = min y).

The maps are those of ``tests/planning/test_prior_registration.py``: an L of corridors, and an empty room
whose prior is split by walls. A prior is the truth moved as one block (SPEC §4.6), so the truth
is known: the registered PVP should be the true one.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from alcon.planners.base import Choice
from alcon.planners.belief import BeliefConfig, BeliefPlanner
from alcon.planners.geometric import NearestFrontier
from alcon.planners.registered import RegisteredBeliefPlanner, RegisteredConfig, Route, _detour_m
from alcon.planning.decision import Decision
from alcon.planning.prior_registration import RigidTransform
from alcon.sim.detection import DetectionConfig
from alcon.sim.observation import Observation
from alcon.sim.prior import Drift, Prior
from alcon.sim.robot import RobotModel
from alcon.world.geodesic import GridGraph
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid

FIXED = RobotModel(detection=DetectionConfig(detectability_sigma=0.0))


def xy(cell: tuple[float, float]) -> tuple[float, float]:
    return ((cell[1] + 0.5) * 0.1, (cell[0] + 0.5) * 0.1)


def decision(internal: np.ndarray, prior: np.ndarray, pred_xy: tuple[float, float], k_m: float, robot: tuple[int, int]) -> Decision:
    grid = Grid.from_cells(internal)
    rows, cols = internal.shape
    obs = Observation(grid, (slice(0, rows), slice(0, cols)), robot, xy(robot), 0.0, (), ("bed",),
                      Prior(Grid.from_cells(prior), (pred_xy,), (k_m,)), 5, np.array([robot]), np.full(internal.shape, np.inf))
    return Decision(obs, RobotModel())


def belief_cells_xy(planner: BeliefPlanner) -> np.ndarray:
    assert planner.belief is not None
    rc = np.argwhere(planner.belief > 0) + planner.belief_offset
    out: np.ndarray = (rc[:, ::-1] + 0.5) * 0.1
    return out


def test_a_good_fit_moves_the_belief_to_the_registered_pvp_and_narrows_it(prior_l_corridor: Callable[[], np.ndarray]) -> None:
    truth = prior_l_corridor()
    pvp = xy((68, 120))  # in the west-east arm, 6.5 m east of the corner
    prior = Drift(pvp, (1.0, 0.5), 0.0).moved_grid(Grid.from_cells(truth)).cells
    pred = (pvp[0] + 1.0, pvp[1] + 0.5)
    d = decision(truth, prior, pred, 2.5, (68, 60))
    planner = RegisteredBeliefPlanner(NearestFrontier(), robot=FIXED)
    planner.reset(d.obs, np.random.default_rng(0))
    choice = planner.plan(d)
    (shown,) = choice.registrations
    assert shown.used and not shown.dropped and shown.registration is not None
    # The registration undoes the drift: the belief's centre is the true PVP, within a cell.
    assert math.dist(shown.centre_xy, pvp) <= 0.1 * math.sqrt(2)
    # The disk narrows from K = 2.5 m to the registration's 95% radius plus 0.5 m, at least 1 m.
    assert shown.radius_m == pytest.approx(max(1.0, shown.registration.radius95_m + 0.5)) and shown.radius_m < 2.5
    cells = belief_cells_xy(planner)
    assert len(cells) and np.hypot(*(cells - pvp).T).max() <= shown.radius_m + 0.1
    # alcon+ on the same decision keeps the disk of K around the prediction.
    plain = BeliefPlanner(NearestFrontier(), robot=FIXED)
    plain.reset(d.obs, np.random.default_rng(0))
    plain.plan(d)
    far = np.hypot(*(belief_cells_xy(plain) - pred).T)
    assert far.max() > 2.0 and far.max() <= 2.5 + 0.1


def test_a_poor_fit_keeps_the_belief_and_three_in_a_row_fail_the_prior(
    prior_split_room: Callable[[], tuple[np.ndarray, np.ndarray]],
) -> None:
    # The robot's room is empty; the prior splits it with three walls each way (fitness 280 / 853).
    internal, prior = prior_split_room()
    internal[11:110, 100:110] = UNKNOWN  # an unexplored east strip: frontiers for the fallback
    centre = xy((60, 60))
    d = decision(internal, prior, centre, 1.0, (60, 50))
    # alcon+'s own monitor off (the disk lies in known, landmark-free floor): only the fitness speaks.
    planner = RegisteredBeliefPlanner(NearestFrontier(), config=RegisteredConfig(belief=BeliefConfig(failure_mass=0.0)), robot=FIXED)
    planner.reset(d.obs, np.random.default_rng(0))
    for step in range(3):
        choice = planner.plan(d)
        (shown,) = choice.registrations
        assert shown.registration is not None and not shown.registration.fits and shown.registration.overlap >= 100
        assert not shown.used and shown.centre_xy == centre and shown.radius_m == 1.0
        assert shown.dropped == (step == 2)
        assert planner.prior_failed == (step == 2)
    assert choice.reason == "recovery"  # the fallback's frontier, as after a failed belief (SPEC §4.7)


def test_a_closed_door_lengthens_the_routes_through_it() -> None:
    # A wall along row 20 with two doors, at cols 10..14 (west) and 50..54 (east); the PVP lies
    # north of it at (30, 12). Frontier goals south of the wall at (10, 12) and (10, 52).
    cells = np.full((41, 65), FREE, dtype=np.uint8)
    cells[20, :] = OCCUPIED
    cells[20, 8:17] = FREE
    cells[20, 48:57] = FREE
    goals = np.array([[10, 12], [10, 52]])
    source = np.array([30, 12])

    def detours(grid: np.ndarray) -> np.ndarray:
        from alcon.world.traversability import traversable_mask

        passable = traversable_mask(Grid.from_cells(grid), 0.18, unknown_blocks=False)
        field = GridGraph.build(passable, 0.1).field(source[None, :]).distance_m
        out: np.ndarray = _detour_m(Route(field, np.zeros(2, dtype=np.int64), source), goals, 0.1, 30.0)
        return out

    open_doors = detours(cells)
    assert open_doors[0] == pytest.approx(0.0, abs=1e-9)  # straight through the west door: the octile distance
    closed = cells.copy()
    closed[20, 8:17] = OCCUPIED  # the west door seen closed
    shut = detours(closed)
    # Now the west goal goes round by the east door, whose cells clear of the wall's corners by the
    # robot's 3 x 3 footprint are cols 49..55: diagonally to (19, 49), 37 + 9 (sqrt 2 - 1) cells,
    # through the door, 2 cells, and on to the PVP, 37 + 9 (sqrt 2 - 1) cells; less the straight
    # 20 cells.
    assert shut[0] == pytest.approx((2 * (37 + 9 * (math.sqrt(2) - 1)) + 2 - 20) * 0.1)
    assert shut[1] == pytest.approx(open_doors[1])  # the east goal's route did not pass the west door
    # Nothing reaches the PVP: no detour says anything.
    sealed = closed.copy()
    sealed[20, :] = OCCUPIED
    assert (detours(sealed) == 0.0).all()


def wall_with_a_gap() -> tuple[np.ndarray, np.ndarray]:
    """The internal map and the prior of the route tests: the robot knows the free south (rows
    0..15); the prior shows the rest, a wall along row 25 with one gap, cols 50..56."""
    prior = np.full((41, 65), FREE, dtype=np.uint8)
    prior[25, :] = OCCUPIED
    prior[25, 50:57] = FREE
    internal = np.full_like(prior, UNKNOWN)
    internal[:16] = FREE
    return internal, prior


def test_routes_cross_the_prior_where_the_robot_has_not_been() -> None:
    # The PVP lies north of the wall, at (35, 12). Nothing of the prior's walls is known yet, so
    # there is nothing to register: the route runs to the prediction.
    internal, prior = wall_with_a_gap()
    d = decision(internal, prior, xy((35, 12)), 1.0, (5, 32))
    planner = RegisteredBeliefPlanner(NearestFrontier(), config=RegisteredConfig(prior_routes=True), robot=FIXED)
    planner.reset(d.obs, np.random.default_rng(0))
    (shown,) = planner.plan(d).registrations
    assert shown.registration is None and not shown.used
    (route,) = planner._routes
    assert route is not None
    west, east = _detour_m(route, np.array([[15, 12], [15, 52]]), 0.1, 30.0)
    # The gap's cells clear of its corners by the robot's 3 x 3 footprint are cols 51..55, rows
    # 24..26 the wall's blocked band. East: to (24, 51), 9 + (sqrt 2 - 1) cells, through, 2, on to
    # the PVP, 39 + 9 (sqrt 2 - 1); less the octile 40 + 20 (sqrt 2 - 1). West: 39 + 9 (sqrt 2 - 1)
    # to the gap, 2, and as far back; less the straight 20.
    assert east == pytest.approx((50 + 10 * (math.sqrt(2) - 1) - 40 - 20 * (math.sqrt(2) - 1)) * 0.1)
    assert west == pytest.approx((2 * (39 + 9 * (math.sqrt(2) - 1)) + 2 - 20) * 0.1)
    # Without prior routes (the default), only a registered candidate has one.
    old = RegisteredBeliefPlanner(NearestFrontier(), robot=FIXED)
    old.reset(d.obs, np.random.default_rng(0))
    old.plan(d)
    assert old._routes == [None]


def test_a_followed_route_leads_to_its_last_cell_the_robot_can_reach() -> None:
    # The route from the robot at (5, 32) to the gap's corner (24, 51)
    # is the diagonal (5 + t, 32 + t), the one shortest way; along it, the internal map reaches
    # only its known rows, by the same diagonal.
    internal, prior = wall_with_a_gap()
    d = decision(internal, prior, xy((35, 12)), 1.0, (5, 32))
    planner = RegisteredBeliefPlanner(NearestFrontier(), config=RegisteredConfig(prior_routes=True, follow_routes=True),
                                      robot=FIXED)
    planner.reset(d.obs, np.random.default_rng(0))
    choice = planner.plan(d)
    assert choice.reason == "route"
    assert choice.subgoal is not None
    # The known rows end at 15: the diagonal's cell there, (15, 42), 10 sqrt 2 cells away.
    assert choice.subgoal.cell == (15, 42)
    assert d.distance_m(np.array([(15, 42)]))[0] == pytest.approx(10 * 0.1 * math.sqrt(2))
    # It faces the route 1 m (10 cells) on: the diagonal ends at the gap's corner, (24, 51), 9
    # cells on, and the route turns north through the gap, to (25, 51).
    assert choice.subgoal.look_at_xy == pytest.approx(xy((25, 51)))
    # Within the disk's radius plus 2 m of the PVP, along the route, alcon+'s search takes over.
    wide = decision(internal, prior, xy((35, 12)), 7.0, (5, 32))
    planner.reset(wide.obs, np.random.default_rng(0))
    assert planner.plan(wide).reason != "route"


def test_a_registered_disk_searched_out_is_given_up_for_alcon_plus_disk(prior_l_corridor: Callable[[], np.ndarray]) -> None:
    truth = prior_l_corridor()
    pvp = xy((68, 120))
    prior = Drift(pvp, (1.0, 0.5), 0.0).moved_grid(Grid.from_cells(truth)).cells
    pred = (pvp[0] + 1.0, pvp[1] + 0.5)
    first = decision(truth, prior, pred, 2.5, (68, 60))
    planner = RegisteredBeliefPlanner(NearestFrontier(), robot=FIXED)
    planner.reset(first.obs, np.random.default_rng(0))
    (shown,) = planner.plan(first).registrations
    assert shown.used
    # Then everything within 2.7 m of the true PVP is seen from 0.5 m (a landmark there would have
    # been recognised), the registered disk and every landmark cell within 1.6 m of it: its mass is
    # gone, while alcon+'s disk keeps some.
    rr, cc = np.mgrid[0:200, 0:200]
    view_m = np.where(np.hypot(rr - 68, cc - 120) <= 27, 0.5, np.inf)
    second = decision(truth, prior, pred, 2.5, (68, 60))
    object.__setattr__(second.obs, "view_distance_m", view_m)
    for _ in range(2):  # and it stays given up
        (shown,) = planner.plan(second).registrations
        assert shown.registration is not None and not shown.used
        assert shown.centre_xy == pred and shown.radius_m == 2.5
    assert not planner.prior_failed


def corridor_decision(prior_shift_cells: int, pred_cell: tuple[int, int], anchored: bool = True,
                      door_col: int | None = None, known_to: int = 60) -> Decision:
    """A 1.6 m corridor (rows 60..75, cols 10..190, walled one cell thick), known to the robot at
    (68, 20) up to column ``known_to``; its prior is the corridor moved ``prior_shift_cells`` east
    (0.1 m each), K = 3 m; with ``door_col`` the world has the corridor closed there since."""
    truth = np.full((140, 200), UNKNOWN, dtype=np.uint8)
    truth[59:77, 9:192] = OCCUPIED
    truth[60:76, 10:191] = FREE
    prior = np.full_like(truth, UNKNOWN)
    prior[:, prior_shift_cells:] = truth[:, : 200 - prior_shift_cells]
    internal = truth.copy()
    if door_col is not None:
        internal[60:76, door_col] = OCCUPIED
    internal[:, known_to + 1 :] = UNKNOWN
    robot = (68, 20)
    obs = Observation(Grid.from_cells(internal), (slice(0, 140), slice(0, 200)), robot, xy(robot), 0.0, (), ("bed",),
                      Prior(Grid.from_cells(prior), (xy(pred_cell),), (3.0,), anchored=anchored), 5, np.array([robot]),
                      np.full(internal.shape, np.inf))
    return Decision(obs, RobotModel())


def planned(d: Decision) -> tuple[RegisteredBeliefPlanner, Choice]:
    planner = RegisteredBeliefPlanner(NearestFrontier(), robot=FIXED)
    planner.reset(d.obs, np.random.default_rng(0))
    return planner, planner.plan(d)


@pytest.mark.parametrize("shift", [0, 5])
def test_on_an_anchored_prior_the_robot_drives_the_priors_route(shift: int) -> None:
    # The prediction lies 16 m down the corridor on the prior. Tracked (the window holds the
    # corridor's west end, so the shift is seen: the transform moves the prior 0.5 m west), the
    # route runs along row 68; its farthest cell the internal map reaches is the known area's
    # last column, 60, facing the route 1 m beyond it.
    planner, choice = planned(corridor_decision(shift, (68, 180 + shift)))
    assert planner.transform.tx_m == pytest.approx(-0.1 * shift) and planner.transform.ty_m == 0.0
    assert planner.transform.theta_rad == 0.0
    assert choice.reason == "route" and choice.subgoal is not None
    assert choice.subgoal.cell == (68, 60) and choice.subgoal.look_at_xy == pytest.approx(xy((68, 70)))
    assert choice.tracking is not None and choice.tracking.fits  # for the picture: the window as tracked


def test_near_the_prediction_the_belief_search_takes_over_around_the_tracked_pvp() -> None:
    # The prediction (68, 50) on the prior moved 0.5 m east lies 3 m from the robot along the
    # route: within handover_m. The disk moves where the transform puts it, (68, 45), and its K
    # narrows to max(2 m, 0.3 K).
    planner, choice = planned(corridor_decision(5, (68, 50)))
    assert choice.reason == "belief"
    (shown,) = choice.registrations
    assert math.dist(shown.centre_xy, xy((68, 45))) <= 0.1 * math.sqrt(2) and shown.radius_m <= 2.0 and shown.tracked


def test_a_rigid_prior_is_not_tracked_and_a_closed_route_is_not_driven() -> None:
    planner, choice = planned(corridor_decision(5, (68, 185), anchored=False))
    assert choice.reason == "belief" and planner.transform == RigidTransform()
    # Anchored, but the corridor closed at column 40 since the prior, in view: the route is blocked
    # there on the prior and leads nowhere else, so the belief search takes over at once, on the
    # tracked disk (the prior is exact: the prediction itself, K narrowed to 2 m), which no
    # frontier the robot can reach leads to.
    planner, choice = planned(corridor_decision(0, (68, 180), door_col=40))
    assert choice.reason == "done" and choice.subgoal is None
    (shown,) = choice.registrations
    assert shown.centre_xy == pytest.approx(xy((68, 180))) and shown.radius_m == 2.0
    # Not in view (the robot sees only to column 35): the route is driven to the known area's end.
    _, choice = planned(corridor_decision(0, (68, 180), door_col=40, known_to=35))
    assert choice.reason == "route" and choice.subgoal is not None and choice.subgoal.cell == (68, 35)
