"""The episode stepper: the protocol of SPEC §4.9–§4.11 on a hand-made corridor.

The corridor is 1.2 m x 10 m (12 x 100 cells, one-cell walls), a refrigerator in its east end
(rows 4..7, cols 95..98). The robot starts at cell (5, 10), facing east (+x).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from alcon.planners.base import NOTHING, Choice, Planner
from alcon.planners.episode import EpisodeStepper, RobotSide, Step, run_protocol
from alcon.planners.geometric import NearestFrontier
from alcon.planning.decision import Decision, Subgoal
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, TargetSpec
from alcon.sim.scene import Scene
from alcon.sim.simulation import Simulation
from alcon.world.workspace import Workspace

START = (5, 10)


@pytest.fixture(scope="module")
def scene(corridor: Callable[..., Workspace]) -> Scene:
    return Scene(corridor())


def spec(scene: Scene) -> EpisodeSpec:
    target = TargetSpec(0, "refrigerator", (9.7, 0.6), (0.4, 0.4), (5, 85), (8.55, 0.55), 1.0, (8.55, 0.55), 0.0, False)
    xy = scene.grid.cell_to_world(START)
    return EpisodeSpec(0, 0, "corridor", START, (float(xy[0]), float(xy[1])), 0.0, (target,), 6.9)


def stepper(scene: Scene, **config: float) -> EpisodeStepper:
    sim = Simulation(scene, spec(scene), EpisodeConfig(**config), np.random.default_rng(1))  # type: ignore[arg-type]
    return EpisodeStepper(sim, np.random.default_rng(2))


class Recorder(Planner):
    """nf, remembering at which decisions it was asked."""

    name = "recorder"

    def __init__(self) -> None:
        self.inner = NearestFrontier()
        self.asked: list[int] = []

    def reset(self, obs, rng) -> None:  # type: ignore[no-untyped-def]
        super().reset(obs, rng)
        self.inner.reset(obs, rng)

    def choose(self, decision: Decision) -> Choice:
        self.asked.append(decision.obs.decision)
        return self.inner.choose(decision)


def test_the_start_is_a_nine_view_scan(scene: Scene) -> None:
    s = stepper(scene)
    s.start()
    assert s.sim.decisions == 0 and s.sim.path_m == 0.0
    assert s.sim.yaw_rad == pytest.approx(2 * math.pi * 8 / 9)  # the last of 9 views, 40° apart
    assert s.in_warmup and not s.done


def test_the_planner_decides_only_after_the_random_frontier_decisions(scene: Scene) -> None:
    assert EpisodeConfig().rf_decisions == 5  # SPEC §4.9
    # Two here: down the corridor, random frontiers reach the refrigerator in three decisions.
    s = stepper(scene, rf_decisions=2)
    recorder = Recorder()
    calls: list[Step] = []
    s_times = run_protocol(s.sim, recorder, s.rng, trace=calls.append)
    assert recorder.asked and recorder.asked[0] == 2
    assert len(s_times) == s.sim.decisions == len(calls) - 1 and calls[-1].final
    assert all(c.planner is recorder for c in calls)


def test_two_idle_decisions_end_the_episode(scene: Scene) -> None:
    s = stepper(scene)
    s.start()
    s.execute(s.decision(), None)
    assert (s.idle, s.stopped, s.done) == (1, False, False)
    s.execute(s.decision(), None)
    assert (s.sim.decisions, s.stopped, s.done) == (2, True, True)
    assert s.sim.path_m == 0.0


def test_an_unreachable_subgoal_is_blacklisted_after_a_scan(scene: Scene) -> None:
    s = stepper(scene)
    s.start()
    s.execute(s.decision(), Subgoal((0, 50)))  # a wall cell: no path
    assert s.ledger.blacklist == [(0, 50)] and s.idle == 1 and s.sim.path_m == 0.0


def test_a_subgoal_reached_twice_is_given_up_and_look_at_is_faced(scene: Scene) -> None:
    s = stepper(scene)
    s.start()
    goal = Subgoal((5, 20), look_at_xy=(2.05, 1.05))  # from cell (5, 20), i.e. (2.05, 0.55): due +y
    s.execute(s.decision(), goal)
    assert s.sim.cell == (5, 20) and s.sim.path_m == pytest.approx(1.0)
    assert s.sim.yaw_rad == pytest.approx(math.pi / 2)
    assert s.ledger.reached == {(5, 20): 1} and s.ledger.blacklist == []
    s.execute(s.decision(), Subgoal((5, 15)))
    s.execute(s.decision(), goal)
    assert s.ledger.reached[(5, 20)] == 2 and s.ledger.blacklist == [(5, 20)]
    assert s.sim.decisions == 3 and s.sim.path_m == pytest.approx(2.0)


def test_the_budget_ends_the_episode(scene: Scene) -> None:
    s = stepper(scene, max_decisions=1)
    s.start()
    s.execute(s.decision(), Subgoal((5, 12)))
    assert s.done and s.sim.out_of_budget and not s.sim.success


def test_nothing_left_is_the_done_choice(scene: Scene) -> None:
    assert NOTHING.subgoal is None and NOTHING.reason == "done" and NOTHING.cell is None


def test_the_robot_side_executes_a_waypoint_on_its_own_geometry(scene: Scene) -> None:
    # The robot side alone (no planner, no stream): the waypoint (2.05, 0.55) m is cell (5, 20);
    # it drives there on its own map and faces the look-at point due +y, as execute does.
    side = RobotSide(stepper(scene).sim)
    first = side.start()
    assert first.decision == 0 and side.sim.yaw_rad == pytest.approx(2 * math.pi * 8 / 9)
    assert side.decision().robot is scene.robot
    side.execute_waypoint((2.05, 0.55), (2.05, 1.05))
    assert side.sim.cell == (5, 20) and side.sim.path_m == pytest.approx(1.0)
    assert side.sim.yaw_rad == pytest.approx(math.pi / 2) and side.ledger.reached == {(5, 20): 1}
    side.execute_waypoint((2.05, 0.55), None)  # where it stands: nothing to drive, a scan
    assert (side.idle, side.stopped) == (1, False) and side.ledger.blacklist == [(5, 20)]
    side.execute_waypoint((2.07, 0.51), None)  # the same cell again: the second idle decision ends it
    assert side.done and side.sim.decisions == 3 and side.sim.path_m == pytest.approx(1.0)
