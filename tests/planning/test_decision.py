"""The per-decision geometry (:mod:`alcon.planning.decision`) on hand-drawn internal maps.

Maps are text, row 0 first (minimum y): ``.`` free, ``#`` occupied, ``?`` unknown, 0.1 m cells. The
internal-map traversability rule applies: unknown cells do not block, and a free cell is traversable
unless one of its 8 neighbours is occupied (0.18 m robot radius = a 3 x 3 footprint).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from alcon.planning.decision import Decision, Subgoal, _window_with
from alcon.sim.robot import RobotModel

SQRT2 = math.sqrt(2.0)

# Unknown west (col 0) and east (col 11) columns around a free 7 x 10 floor.
EAST_WEST = ["?" + "." * 10 + "?"] * 7


DecisionOf = Callable[..., Decision]


@pytest.fixture
def decision_of(text_map: Callable[[list[str]], np.ndarray], make_observation: Callable[..., Any]) -> DecisionOf:
    """``decision_of(rows, robot, window=None, **decision_kw)``: the Decision on a text map."""

    def build(rows: list[str], robot: tuple[int, int], window: tuple[slice, slice] | None = None, **kw: Any) -> Decision:
        return Decision(make_observation(text_map(rows), robot, window=window), kw.pop("robot_model", RobotModel()), **kw)

    return build


def cell_set(cells: np.ndarray) -> set[tuple[int, int]]:
    return {(int(r), int(c)) for r, c in cells}


# ------------------------------------------------------------------------------------ Subgoal


def test_subgoal_at_takes_any_2_sequence_and_stores_python_ints() -> None:
    goal = Subgoal.at(np.array([3, 4], dtype=np.int64))
    assert goal == Subgoal((3, 4), None)
    assert all(type(v) is int for v in goal.cell)
    assert Subgoal.at(np.array([[2, 7]]), (0.5, 0.25)) == Subgoal((2, 7), (0.5, 0.25))


def test_subgoal_at_refuses_anything_but_two_numbers() -> None:
    with pytest.raises(ValueError):
        Subgoal.at([1, 2, 3])


# ------------------------------------------------------------------------------- the window


def test_window_with_a_cell_inside_is_unchanged() -> None:
    assert _window_with((slice(2, 5), slice(3, 7)), (4, 5)) == (slice(2, 5), slice(3, 7))


def test_window_with_a_cell_outside_grows_to_hold_it() -> None:
    assert _window_with((slice(2, 5), slice(3, 7)), (0, 9)) == (slice(0, 5), slice(3, 10))
    assert _window_with((slice(2, 5), slice(3, 7)), (7, 1)) == (slice(2, 8), slice(1, 7))


def test_an_empty_window_becomes_the_cell_alone() -> None:
    assert _window_with((slice(0, 0), slice(0, 0)), (3, 4)) == (slice(3, 4), slice(4, 5))


# A 10 x 12 unknown map with a free 5 x 6 block (rows 2..6, cols 3..8); the window has a 1-cell margin.
BLOCK = ["?" * 12] * 2 + ["???" + "." * 6 + "???"] * 5 + ["?" * 12] * 3
BLOCK_WINDOW = (slice(1, 8), slice(2, 10))


def test_decision_works_in_the_window_and_speaks_full_grid_cells(decision_of: DecisionOf) -> None:
    d = decision_of(BLOCK, (4, 5), window=BLOCK_WINDOW)
    cells = d.obs.internal.cells
    assert d.offset.tolist() == [1, 2]
    assert d.cells.shape == (7, 8) and np.array_equal(d.cells, cells[1:8, 2:10])
    assert d.to_local((4, 5)).tolist() == [3, 3]
    assert d.to_global((0, 0)).tolist() == [1, 2]
    # The block's 18 border cells are one frontier, returned in full-grid cells.
    (ring,) = d.frontiers
    border = {(r, c) for r in range(2, 7) for c in range(3, 9) if r in (2, 6) or c in (3, 8)}
    assert len(border) == 18 and cell_set(ring.cells) == border
    assert ring.centroid.tolist() == [4.0, 5.5]
    assert ring.size_m == pytest.approx(1.8)
    assert d.distance_m((2, 5)) == pytest.approx(0.2)
    assert d.distance_m((0, 0)) == np.inf  # outside the window
    assert d.path_to((0, 0)).shape == (0, 2)
    # Corner cell (9, 11) lies outside the window: the nearest reachable cell is the block's corner (6, 8).
    assert d.nearest_reachable((1.15, 0.95)).tolist() == [6, 8]


def test_a_robot_outside_the_window_widens_it_and_stands_where_it_stands(decision_of: DecisionOf) -> None:
    d = decision_of(BLOCK, (9, 0), window=BLOCK_WINDOW)
    assert d.offset.tolist() == [1, 0]
    assert d.cells.shape == (9, 10)
    assert d.distance_m((9, 0)) == 0.0
    # Its cell is unknown and so are its neighbours: it is the only reachable cell.
    assert d.reachable_cells().tolist() == [[9, 0]]
    assert d.nearest_reachable((0.55, 0.45)).tolist() == [9, 0]
    assert d.frontiers == []


# ------------------------------------------------------------------------ distances and paths


def test_geodesic_distance_is_octile_in_the_open(decision_of: DecisionOf) -> None:
    d = decision_of(["." * 8] * 6, robot=(1, 1))
    # (1, 1) -> (3, 6): 2 rows and 5 columns = 2 diagonal + 3 straight steps.
    assert d.distance_m((3, 6)) == pytest.approx(0.3 + 0.2 * SQRT2)
    assert d.distance_m([[1, 1], [1, 4], [4, 4]]) == pytest.approx([0.0, 0.3, 0.3 * SQRT2])
    path = d.path_to((3, 6))
    assert path[0].tolist() == [1, 1] and path[-1].tolist() == [3, 6]
    assert len(path) == 6  # 5 steps
    steps = np.diff(path, axis=0)
    assert np.abs(steps).max() == 1
    assert 0.1 * np.hypot(steps[:, 0], steps[:, 1]).sum() == pytest.approx(0.3 + 0.2 * SQRT2)


# An occupied column (col 4, rows 0..4): with its 1-cell inflation, rows 0..5 of cols 3..5 are not
# traversable, and the only way past is row 6.
WALL = ["....#...."] * 5 + ["........."] * 2


def test_geodesic_distance_goes_round_a_wall(decision_of: DecisionOf) -> None:
    d = decision_of(WALL, robot=(1, 1))
    # (1,1) -> (5,2) -> (6,3): 3 straight + 2 diagonal; (6,3) -> (6,5): 2 straight;
    # (6,5) -> (5,6) -> (1,7): 2 diagonal + 3 straight.
    expected_m = 0.8 + 0.4 * SQRT2
    assert d.distance_m((1, 7)) == pytest.approx(expected_m)
    path = d.path_to((1, 7))
    assert path[0].tolist() == [1, 1] and path[-1].tolist() == [1, 7]
    assert {(6, 3), (6, 4), (6, 5)} <= cell_set(path)
    steps = np.diff(path, axis=0)
    assert 0.1 * np.hypot(steps[:, 0], steps[:, 1]).sum() == pytest.approx(expected_m)
    assert d.distance_m((2, 4)) == np.inf  # inside the inflated wall
    assert d.path_to((2, 4)).shape == (0, 2)


def test_nearest_reachable_is_the_euclidean_nearest_traversable_cell(decision_of: DecisionOf) -> None:
    # A 3-cell occupied block at col 7, rows 3..5: cols 6..8 of rows 2..6 are not traversable.
    rows = ["........."] * 3 + [".......#."] * 3 + ["........."] * 3
    d = decision_of(rows, robot=(4, 1))
    # The centre of cell (4, 7) is (0.75, 0.45) m; (4, 5) is 2 cells away, every other reachable cell farther.
    assert d.nearest_reachable((0.75, 0.45)).tolist() == [4, 5]
    assert d.nearest_reachable((0.15, 0.45)).tolist() == [4, 1]


# --------------------------------------------------------------------------------- frontiers


def test_two_frontiers_with_their_goals(decision_of: DecisionOf) -> None:
    west, east = decision_of(EAST_WEST, robot=(3, 5)).frontiers
    assert cell_set(west.cells) == {(r, 1) for r in range(7)}
    assert cell_set(east.cells) == {(r, 10) for r in range(7)}
    assert west.goal.tolist() == [3, 1] and east.goal.tolist() == [3, 10]
    assert west.distance_m == pytest.approx(0.4) and east.distance_m == pytest.approx(0.5)


def test_a_cluster_within_two_cells_of_a_blacklisted_cell_is_skipped(decision_of: DecisionOf) -> None:
    # (3, 3) is exactly 2 cells from the west frontier's (3, 1): skipped.
    (only,) = decision_of(EAST_WEST, robot=(3, 5), blacklist=[(3, 3)]).frontiers
    assert only.goal.tolist() == [3, 10]
    # (3, 4) is 3 cells from it: both stay.
    assert len(decision_of(EAST_WEST, robot=(3, 5), blacklist=[(3, 4)]).frontiers) == 2
    # Both blacklisted: nothing, also not through the small-cluster fallback.
    assert decision_of(EAST_WEST, robot=(3, 5), blacklist=[(3, 3), (3, 8)]).frontiers == []


# A free 7 x 9 floor with one unknown cell at (3, 3): its four 4-neighbours are one 0.4 m frontier.
HOLE = ["........."] * 3 + ["...?....."] + ["........."] * 3
HOLE_FRONTIER = {(2, 3), (3, 2), (3, 4), (4, 3)}


def test_a_small_cluster_is_kept_when_it_is_the_only_one(decision_of: DecisionOf) -> None:
    (small,) = decision_of(HOLE, robot=(6, 6)).frontiers
    assert cell_set(small.cells) == HOLE_FRONTIER
    assert small.size_m == pytest.approx(0.4)  # under the 0.5 m minimum


def test_a_small_cluster_is_dropped_when_a_large_one_exists(decision_of: DecisionOf) -> None:
    rows = [r[:8] + "?" for r in HOLE]  # col 8 unknown: a 0.7 m frontier on col 7
    (large,) = decision_of(rows, robot=(6, 5)).frontiers
    assert cell_set(large.cells) == {(r, 7) for r in range(7)}
    # A lower minimum keeps both.
    both = decision_of(rows, robot=(6, 5), min_frontier_size_m=0.3).frontiers
    assert sorted(len(f.cells) for f in both) == [4, 7]


# --------------------------------------------------------------------------- unknown side


@pytest.mark.parametrize(
    ("rows", "expected_rad"),
    [
        (["." * 8 + "?"] * 9, 0.0),  # unknown column at +x
        (["." * 9] * 8 + ["?" * 9], math.pi / 2),  # unknown row at +y
        (["." * 8 + "?"] * 8 + ["?" * 9], math.pi / 4),  # both: mean (100/17, 100/17), on the diagonal
    ],
)
def test_unknown_side_yaw_faces_the_mean_unknown_cell(rows: list[str], expected_rad: float, decision_of: DecisionOf) -> None:
    d = decision_of(rows, robot=(4, 4))
    assert d.unknown_side_yaw((4, 4)) == pytest.approx(expected_rad)


def test_unknown_side_yaw_is_none_without_unknown_or_when_it_balances(decision_of: DecisionOf) -> None:
    assert decision_of(["." * 9] * 9, robot=(4, 4)).unknown_side_yaw((4, 4)) is None
    balanced = decision_of(["?" + "." * 7 + "?"] * 9, robot=(4, 4))  # cols 0 and 8: mean offset 0
    assert balanced.unknown_side_yaw((4, 4)) is None


def test_unknown_side_yaw_looks_only_within_its_radius(decision_of: DecisionOf) -> None:
    d = decision_of(["." * 8 + "?"] * 9, robot=(4, 1))
    assert d.unknown_side_yaw((4, 1), radius_m=0.5) is None  # cols 0..6 only
    assert d.unknown_side_yaw((4, 1), radius_m=1.0) == pytest.approx(0.0)
