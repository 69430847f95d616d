"""The one episode stepper: the LD-ALC protocol around a :class:`~alcon.sim.simulation.Simulation`
(SPEC §4.9–§4.11, §3 "Motion").

:class:`EpisodeStepper` holds the protocol and nothing else: the start scan, the first S = 5
decisions by the random-frontier planner, driving to a subgoal (with bumps and views every
0.25 m), the subgoal blacklist, the "reached twice" rule, facing a subgoal's ``look_at_xy`` or
unknown side on arrival, the budget and success. Whoever chooses the subgoals after phase 1 (a
:class:`~alcon.planners.base.Planner` in :func:`run_protocol`, an agent's action in the Gymnasium
env) hands them to :meth:`EpisodeStepper.execute`. A trace callback watches each decision.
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

    The stepper keeps one per episode, and so does the waypoint module for a robot, so the two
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


class EpisodeStepper:
    """The LD-ALC protocol: phase 1, execution of subgoals, and when the episode ends."""

    def __init__(self, sim: Simulation, rng: np.random.Generator):
        """``rng`` is the planner stream; phase 1's random-frontier planner draws from it too."""
        self.sim = sim
        self.rng = rng
        self.warmup = RandomFrontier()
        self.ledger = SubgoalLedger()
        """Subgoals given up on, and how often each was reached."""
        self.idle = 0
        """Consecutive decisions without a move."""
        self.stopped = False
        """Two idle decisions in a row: nothing reachable is left to do."""

    def start(self, planner: Planner | None = None) -> Observation:
        """The start scan; resets ``planner`` (if any) and phase 1's planner on its observation."""
        self.sim.scan()
        first = self.sim.observation()
        if planner is not None:
            planner.reset(first, self.rng)
        self.warmup.reset(first, self.rng)
        return first

    @property
    def in_warmup(self) -> bool:
        """Whether the next decision is one of phase 1's (SPEC §4.9)."""
        return self.sim.decisions < self.sim.config.rf_decisions

    @property
    def done(self) -> bool:
        return self.sim.done or self.stopped

    def decision(self) -> Decision:
        """The geometry of the next decision, with the blacklist applied."""
        return Decision(self.sim.observation(), blacklist=self.ledger.blacklist)

    def choose(self, decision: Decision, planner: Planner) -> Choice:
        """Phase 1's random frontier, then ``planner``."""
        return (self.warmup if self.in_warmup else planner).plan(decision)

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
        look = goal.look_at_xy
        if look is not None:
            xy = sim.world_xy
            sim.turn_to(float(np.arctan2(look[1] - xy[1], look[0] - xy[0])))
            return
        yaw = decision.unknown_side_yaw(goal.cell)
        if yaw is not None:
            sim.turn_to(yaw)
        if self.ledger.reached.get(goal.cell, 0) >= 1 and decision.unknown_side_yaw(goal.cell) is not None:
            sim.scan()  # the frontier's far side was not covered by one view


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
