"""The one episode stepper: the LD-ALC protocol around a :class:`~alcon.sim.simulation.Simulation`
(SPEC §4.9–§4.11, §3 "Motion").

:class:`RobotSide` is the robot's part, the one robot-side loop: the start scan, driving to a
subgoal on its own map with its own radius (with bumps and views every 0.25 m), facing a
subgoal's ``look_at_xy`` or unknown side on arrival, the "reached twice" look-around, two idle
decisions ending the episode, the budget and success. :class:`EpisodeStepper` adds the protocol's
choosing: the first S = 5 decisions by the random-frontier planner and the subgoal blacklist.
Whoever chooses the subgoals hands them to :meth:`RobotSide.execute`: a
:class:`~alcon.planners.base.Planner` after phase 1 in :func:`run_protocol`, an agent's action in
the Gymnasium env; the waypoint module (:func:`alcon.planners.waypoint.play_episode`) and a planner
node over ROS (:mod:`alcon.ros.robot`) hand waypoints to :meth:`RobotSide.execute_waypoint`. A
trace callback watches each decision.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from alcon.planners.base import Choice, Planner
from alcon.planners.geometric import RandomFrontier
from alcon.planning.decision import Decision, Subgoal
from alcon.sim.observation import Observation
from alcon.sim.simulation import Simulation
from alcon.world.grid import heading_rad

REACHED_CELLS: int = 2
"""A subgoal is reached when the robot stops within this many cells of it (Manhattan)."""


@dataclass(frozen=True, eq=False)
class Step:
    """What a trace sees: one decision before it is executed, or the final state."""

    sim: Simulation
    """The episode's simulation (read only)."""
    decision: Decision
    """The decision's geometry."""
    choice: Choice | None
    """What was chosen; None on the final call."""
    planner: Planner | None
    """The episode's planner (also during phase 1, when the random-frontier planner chose)."""

    @property
    def final(self) -> bool:
        return self.choice is None


Trace = Callable[[Step], None]


@dataclass
class SubgoalLedger:
    """Which subgoals are given up on, and how often each was reached (explore_lite's blacklist).

    The robot side keeps one per episode, and so does the waypoint module for a robot, so the two
    give up on the same subgoals.
    """

    blacklist: list[tuple[int, int]] = field(default_factory=list)
    """Subgoals given up on: their frontier clusters are skipped."""
    reached: dict[tuple[int, int], int] = field(default_factory=dict)
    """How often each subgoal was reached."""

    def give_up(self, cell: tuple[int, int]) -> None:
        """A subgoal that could not be driven to is not proposed again."""
        self.blacklist.append(cell)

    def arrived(self, goal: tuple[int, int], at: tuple[int, int]) -> bool:
        """Record a drive to ``goal`` that ended at ``at``; whether it counts as reached. A frontier
        that stays open after a second visit is given up on."""
        if abs(at[0] - goal[0]) + abs(at[1] - goal[1]) > REACHED_CELLS:
            return False
        self.reached[goal] = self.reached.get(goal, 0) + 1
        if self.reached[goal] >= 2:
            self.blacklist.append(goal)
        return True

    def shifted(self, d_rows: int, d_cols: int) -> SubgoalLedger:
        """The same ledger in a grid whose cell (0, 0) moved by ``(-d_rows, -d_cols)``."""
        return SubgoalLedger([(r + d_rows, c + d_cols) for r, c in self.blacklist],
                             {(r + d_rows, c + d_cols): n for (r, c), n in self.reached.items()})


class RobotSide:
    """The robot's part of an episode: driving, looking and arriving, and when it ends."""

    def __init__(self, sim: Simulation):
        self.sim = sim
        self.ledger = SubgoalLedger()
        """Subgoals given up on, and how often each was reached."""
        self.idle = 0
        """Consecutive decisions without a move."""
        self.stopped = False
        """Two idle decisions in a row: nothing reachable is left to do."""

    def start(self) -> Observation:
        """The start scan (SPEC §3); returns what the robot knows after it."""
        self.sim.scan()
        return self.sim.observation()

    @property
    def done(self) -> bool:
        return self.sim.done or self.stopped

    def decision(self) -> Decision:
        """The geometry of the next decision on the robot's own map, for the scene's robot, with
        the blacklist applied."""
        return Decision(self.sim.observation(), self.sim.scene.robot, blacklist=self.ledger.blacklist)

    def execute(self, decision: Decision, goal: Subgoal | None) -> None:
        """Spend one decision on ``goal``: drive there and look, or scan when nothing is reachable."""
        sim = self.sim
        sim.decisions += 1
        path = decision.path_to(goal.cell) if goal is not None else np.zeros((0, 2), np.int64)
        if len(path) <= 1:
            # Nothing reachable to do: look around once; twice in a row ends the episode.
            self.idle += 1
            if self.idle >= 2:
                self.stopped = True
                return
            sim.scan()
            if goal is not None:
                self.ledger.give_up(goal.cell)
            return
        assert goal is not None
        self.idle = 0
        sim.follow(path)
        if sim.done:
            return
        self.ledger.arrived(goal.cell, sim.cell)
        if goal.look_at_xy is not None:
            sim.turn_to(heading_rad(sim.world_xy, goal.look_at_xy))
            return
        yaw = decision.unknown_side_yaw(goal.cell)
        if yaw is not None:
            sim.turn_to(yaw)
        if self.ledger.reached.get(goal.cell, 0) >= 1 and decision.unknown_side_yaw(goal.cell) is not None:
            sim.scan()  # the frontier's far side was not covered by one view

    def execute_waypoint(self, goal_xy: tuple[float, float], look_at_xy: tuple[float, float] | None) -> None:
        """Spend one decision on a subgoal given as a point (m), as a robot's path planner takes a
        waypoint: :meth:`execute` on the robot's own geometry (:meth:`decision`)."""
        cell = self.sim.scene.grid.frame.world_to_cell(goal_xy)
        self.execute(self.decision(), Subgoal.at(cell, look_at_xy))


class EpisodeStepper(RobotSide):
    """The LD-ALC protocol: the robot side, phase 1, and the subgoals' chooser."""

    def __init__(self, sim: Simulation, rng: np.random.Generator):
        """``rng`` is the planner stream; phase 1's random-frontier planner draws from it too."""
        super().__init__(sim)
        self.rng = rng
        self.warmup = RandomFrontier()

    def start(self, planner: Planner | None = None) -> Observation:
        """The start scan; resets ``planner`` (if any) and phase 1's planner on its observation."""
        first = super().start()
        if planner is not None:
            planner.reset(first, self.rng)
        self.warmup.reset(first, self.rng)
        return first

    @property
    def in_warmup(self) -> bool:
        """Whether the next decision is one of phase 1's (SPEC §4.9)."""
        return self.sim.decisions < self.sim.config.rf_decisions

    def choose(self, decision: Decision, planner: Planner) -> Choice:
        """Phase 1's random frontier, then ``planner``."""
        return (self.warmup if self.in_warmup else planner).plan(decision)


def run_protocol(sim: Simulation, planner: Planner, rng: np.random.Generator, trace: Trace | None = None) -> list[float]:
    """Play one episode with ``planner`` after phase 1; returns each decision's time (ms).

    A decision's time covers its geometry and the choice, not the driving.
    """
    stepper = EpisodeStepper(sim, rng)
    stepper.start(planner)
    times_ms: list[float] = []
    while not stepper.done:
        t0 = time.perf_counter()
        decision = stepper.decision()
        choice = stepper.choose(decision, planner)
        times_ms.append((time.perf_counter() - t0) * 1e3)
        if trace is not None:
            trace(Step(sim, decision, choice, planner))
        stepper.execute(decision, choice.subgoal)
    if trace is not None:
        trace(Step(sim, stepper.decision(), None, planner))
    return times_ms
