"""Prior tracking (:mod:`alcon.planning.prior_tracking`) and the transforms it keeps
(:class:`~alcon.planning.prior_registration.RigidTransform`), on hand-made maps (0.1 m cells,
row 0 = min y)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from alcon.planning.prior_registration import Registration, RigidTransform, warp_prior
from alcon.planning.prior_tracking import TrackingConfig, track_prior
from alcon.sim.prior import Drift
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid


def xy(cell: tuple[float, float]) -> tuple[float, float]:
    return ((cell[1] + 0.5) * 0.1, (cell[0] + 0.5) * 0.1)


def registration(pred_xy: tuple[float, float], d_xy: tuple[float, float], dtheta_deg: float) -> Registration:
    return Registration(pred_xy, d_xy[0], d_xy[1], math.radians(dtheta_deg), np.zeros((3, 3)), 1.0, 100, 0.0, 0.0, True, True,
                        np.zeros((0, 2), dtype=np.int64))


def test_a_transform_moves_points_and_its_inverse_moves_them_back() -> None:
    # A quarter turn, then (1, 2): (1, 0) turns to (0, 1) and lands at (1, 3).
    t = RigidTransform(math.pi / 2, 1.0, 2.0)
    assert t.apply((1.0, 0.0)) == pytest.approx([1.0, 3.0])
    assert t.to_prior((1.0, 3.0)) == pytest.approx([1.0, 0.0])
    pts = np.array([[0.3, -2.0], [5.0, 7.5]])
    assert t.to_prior(t.apply(pts)) == pytest.approx(pts)


def test_a_registration_is_a_transform_and_composes_after_one() -> None:
    # A quarter turn about (1, 0) and no shift: (2, 0) lands at (1, 1), and its centre stays.
    turn = registration((1.0, 0.0), (0.0, 0.0), 90.0)
    assert turn.transform.apply((2.0, 0.0)) == pytest.approx([1.0, 1.0])
    assert turn.transform.apply((1.0, 0.0)) == pytest.approx(turn.registered_xy())
    # Shifted 0.5 m east first: (1.5, 0) reaches (2, 0), which the turn takes to (1, 1).
    step = RigidTransform(0.0, 0.5, 0.0).then(turn)
    assert step.apply((1.5, 0.0)) == pytest.approx([1.0, 1.0])
    assert step.theta_rad == pytest.approx(math.pi / 2)


def test_the_prior_is_placed_by_the_transform_only_around_the_centre() -> None:
    prior = np.full((20, 20), FREE, dtype=np.uint8)
    prior[5, 5] = OCCUPIED
    prior[5, 18] = OCCUPIED
    frame = Grid.from_cells(prior).frame
    # 0.3 m east, in the square of half-side 0.5 m around (0.85, 0.55) (cells rows 0..10, cols 3..13):
    # the wall cell (5, 5) shows at (5, 8), and (5, 5) shows its source (5, 2), free.
    placed = warp_prior(prior, frame, RigidTransform(0.0, 0.3, 0.0), (0.85, 0.55), 0.5)
    assert placed[5, 8] == OCCUPIED and placed[5, 5] == FREE
    assert np.argwhere(placed == OCCUPIED).tolist() == [[5, 8], [5, 18]]  # (5, 18) lies outside the square
    # Cells whose source is off the grid are unknown: the square's west columns 3..5 come from columns 0..2,
    # and a shift 0.6 m east sources columns 3..5 from -3..-1.
    shifted = warp_prior(prior, frame, RigidTransform(0.0, 0.6, 0.0), (0.85, 0.55), 0.5)
    assert (shifted[0:11, 3:6] == UNKNOWN).all() and shifted[5, 11] == OCCUPIED


def test_tracking_recovers_a_shift_of_the_prior_around_the_robot(prior_l_corridor: Callable[[], np.ndarray]) -> None:
    # The robot stands at the L's corner; the prior is the truth moved 0.4 m east, 0.3 m south and
    # turned 2 degrees about it. From the identity, one step finds the transform back to the truth.
    truth = prior_l_corridor()
    robot = xy((68, 48))
    drift = Drift(robot, (0.4, -0.3), math.radians(2.0))
    prior = drift.moved_grid(Grid.from_cells(truth)).cells
    frame = Grid.from_cells(truth).frame
    moved, reg = track_prior(RigidTransform(), truth, prior, frame, robot)
    assert reg is not None and reg.fits
    for point in (robot, xy((68, 100)), xy((110, 48))):  # the corner, 5 m east, 4 m north
        assert math.dist(moved.apply(drift.apply(np.array(point))), point) <= 0.15
    # Tracked, a second step leaves the transform within a cell of itself.
    again, _ = track_prior(moved, truth, prior, frame, robot)
    assert math.dist(again.apply(robot), moved.apply(robot)) <= 0.1


def test_a_featureless_window_leaves_the_transform_as_it_was() -> None:
    # A straight corridor 20 m long seen from its middle: the 6 m window holds two parallel walls,
    # which fit anywhere along it, so the runner-up is as good as the best and the gate refuses.
    cells = np.full((140, 400), UNKNOWN, dtype=np.uint8)
    cells[59:77, :] = OCCUPIED
    cells[60:76, :] = FREE
    frame = Grid.from_cells(cells).frame
    start = RigidTransform(0.0, 0.2, 0.0)
    moved, reg = track_prior(start, cells, cells, frame, xy((68, 200)), TrackingConfig())
    assert reg is not None and reg.runner_up > TrackingConfig().max_runner_up
    assert moved == start
