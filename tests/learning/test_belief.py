"""``alcon+`` (SPEC §12): negative information, the prior-consistency monitor, multi-PVP success.

The map (41 x 101 cells, row 0 = min y) is a known corridor, rows 1..9 x cols 20..80, walled at
rows 0 and 10 and open (unknown) at both ends, so it has a west frontier (col 20) and an east
frontier (col 80), each 3 m of straight corridor from the robot at (5, 50). Two candidate PVP disks
of K = 1 m lie north of the corridor's two ends, at (15, 20) and (15, 80): each is 1 m from its own
frontier's subgoal and 6 m from the other one, beyond the 3.2 m a view reaches, so the two
frontiers are mirror images.
"""

from __future__ import annotations

import math

import numpy as np

from alcon.learning.belief import BeliefConfig, BeliefPlanner
from alcon.planning.decision import Decision
from alcon.planning.geometric import NearestFrontier
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, TargetSpec
from alcon.sim.observation import Observation
from alcon.sim.prior import Drift, Prior
from alcon.sim.scene import Scene
from alcon.sim.simulation import Simulation
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.workspace import Workspace, WorldObject

ROBOT = (5, 50)
WEST_DISK, EAST_DISK = (15, 20), (15, 80)


def corridor() -> np.ndarray:
    cells = np.full((41, 101), UNKNOWN, dtype=np.uint8)
    cells[0, 19:82] = OCCUPIED
    cells[10, 19:82] = OCCUPIED
    cells[1:10, 20:81] = FREE
    return cells


def hall() -> np.ndarray:
    """A known walled hall, rows 1..39 x cols 1..59, open to unknown space east of col 59."""
    cells = np.full((41, 101), UNKNOWN, dtype=np.uint8)
    cells[0, :60] = OCCUPIED
    cells[40, :60] = OCCUPIED
    cells[:, 0] = OCCUPIED
    cells[1:40, 1:60] = FREE
    return cells


def xy(cell: tuple[int, int]) -> tuple[float, float]:
    return ((cell[1] + 0.5) * 0.1, (cell[0] + 0.5) * 0.1)


def decision(
    cells: np.ndarray, centres: list[tuple[int, int]], k_m: float = 1.0, visited: list[tuple[int, int]] = [ROBOT]
) -> Decision:
    grid = Grid.from_cells(cells)
    prior = Prior(grid, Drift((0.0, 0.0), (0.0, 0.0), 0.0), tuple(xy(c) for c in centres), (k_m,) * len(centres))
    rows, cols = cells.shape
    obs = Observation(grid, (slice(0, rows), slice(0, cols)), ROBOT, xy(ROBOT), 0.0, (), ("mug",), prior, 5,
                      np.array(visited))
    return Decision(obs)


def plan(
    cells: np.ndarray, centres: list[tuple[int, int]], config: BeliefConfig = BeliefConfig(),
    visited: list[tuple[int, int]] = [ROBOT],
) -> BeliefPlanner:
    d = decision(cells, centres, visited=visited)
    planner = BeliefPlanner(NearestFrontier(), config=config)
    planner.reset(d.obs, np.random.default_rng(0))
    planner.last = planner.plan(d)  # type: ignore[attr-defined]
    return planner


def test_the_two_frontiers_are_mirror_images() -> None:
    d = decision(corridor(), [WEST_DISK, EAST_DISK])
    assert sorted((tuple(f.goal), round(f.distance_m, 9)) for f in d.frontiers) == [((5, 20), 3.0), ((5, 80), 3.0)]


def test_negative_information_moves_the_subgoal_away_from_a_seen_region() -> None:
    # The robot once walked through the whole area around the west disk (a room north of the
    # corridor, reached some other way): free, no landmark.
    seen = corridor()
    seen[11:41, 0:41] = FREE
    walk = [(r, c) for r in range(12, 40, 3) for c in range(2, 40, 3)]
    # Without negative information the seen disk is known free (weight 1) and wins over the
    # unknown east disk (weight 0.3) ...
    assert plan(seen, [WEST_DISK, EAST_DISK], BeliefConfig(seen_discount=0.0), walk).last.cell[1] == 20
    # ... with it, having inspected the west disk without the target sends the robot east ...
    assert plan(seen, [WEST_DISK, EAST_DISK], visited=walk).last.cell[1] == 80
    # ... but seeing it only from afar, without going there, proves little.
    assert plan(seen, [WEST_DISK, EAST_DISK]).last.cell[1] == 20


def test_the_monitor_fires_on_a_wrong_prior_and_not_on_a_right_one() -> None:
    # Wrong: the predicted PVP lies in the middle of the observed hall, where the robot has
    # already walked and looked all around. Right: it lies in the unexplored space east of it.
    walk = [(r, c) for r in range(3, 39, 3) for c in range(3, 58, 3)]
    assert plan(hall(), [(20, 20)], visited=walk).prior_failed
    assert not plan(hall(), [(20, 80)], visited=walk).prior_failed
    # Seen only from where the robot stands, 3.3 m away, the hall is not evidence enough.
    assert not plan(hall(), [(20, 20)]).prior_failed


def test_after_a_failed_prior_the_fallback_plans() -> None:
    walk = [(r, c) for r in range(3, 39, 3) for c in range(3, 58, 3)]
    planner = plan(hall(), [(20, 20)], visited=walk)
    d = decision(hall(), [(20, 20)], visited=walk)
    assert planner.plan(d) == NearestFrontier().choose(d)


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
