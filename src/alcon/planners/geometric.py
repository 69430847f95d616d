"""Planners that use geometry alone: ``rf``, ``nf``, ``oracle``, ``oracle-map`` (SPEC §7) and
``oracle-undrifted``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError
from alcon.planners.base import NOTHING, Choice, Planner
from alcon.planning.decision import Decision, Subgoal
from alcon.sim.episodes import EpisodeSpec
from alcon.sim.observation import Observation
from alcon.world.geodesic import GeodesicField, GridGraph
from alcon.world.grid import OCCUPIED, UNKNOWN, Grid
from alcon.world.traversability import traversable_mask


class RandomFrontier(Planner):
    """[paper] A uniformly random reachable frontier cluster; its cell nearest the centroid."""

    name = "rf"
    goes_to_detected_targets = False

    def choose(self, decision: Decision) -> Choice:
        frontiers = decision.frontiers
        if not frontiers:
            return NOTHING
        return Choice(Subgoal.at(frontiers[int(self.rng.integers(len(frontiers)))].goal))


@dataclass(frozen=True)
class NearestFrontierConfig:
    """explore_lite's frontier cost weights."""

    potential_scale: float = 3.0
    """Weight of the geodesic distance (explore_lite default)."""
    gain_scale: float = 1.0
    """Weight of the frontier size (explore_lite default)."""


class NearestFrontier(Planner):
    """[ours] explore_lite: the cluster minimising ``potential·geodesic_m − gain·size_m``."""

    name = "nf"

    def __init__(self, config: NearestFrontierConfig = NearestFrontierConfig()):
        self.config = config

    def choose(self, decision: Decision) -> Choice:
        frontiers = decision.frontiers
        if not frontiers:
            return NOTHING
        c = self.config
        cost = [c.potential_scale * f.distance_m - c.gain_scale * f.size_m for f in frontiers]
        return Choice(Subgoal.at(frontiers[int(np.argmin(cost))].goal))


def facing_points(truth: EpisodeSpec, from_xy: NDArray[np.float64] | None = None) -> list[tuple[float, float]]:
    """Per candidate, the point of the landmark's box nearest its PVP (or ``from_xy``, a point per
    candidate): a 40 degree view from there centred on it sees the landmark."""
    out = []
    for i, t in enumerate(truth.targets):
        (cx, cy), (sx, sy) = t.target_xy, t.target_size_xy
        px, py = t.pvp_xy if from_xy is None else (float(from_xy[i, 0]), float(from_xy[i, 1]))
        out.append((min(max(px, cx - sx / 2), cx + sx / 2), min(max(py, cy - sy / 2), cy + sy / 2)))
    return out


class ToldGoals(Planner):
    """What an oracle is told: per target, the cell it drives to and the landmark point it faces
    there. The cells are the true PVPs, or ``goal_cells`` in a changed world
    (:func:`~alcon.sim.changed.oracle_goal_cells`: where the change hides the landmark from its PVP,
    a cell that sees it)."""

    needs_truth = True

    def __init__(self, truth: EpisodeSpec, goal_cells: NDArray[np.int64] | None = None):
        self._truth = truth
        self._moved = goal_cells is not None
        self._pvps = np.array([t.pvp_cell for t in truth.targets] if goal_cells is None else goal_cells, dtype=np.int64).reshape(-1, 2)
        self._target_xy = facing_points(truth)

    def reset(self, obs: Observation, rng: np.random.Generator) -> None:
        super().reset(obs, rng)
        if self._moved:  # face the landmark from the cells driven to, on the planning grid
            self._target_xy = facing_points(self._truth, obs.internal.cell_to_world(self._pvps))


class Oracle(ToldGoals):
    """[ours] Told the true PVP (K = 0): goes there once reachable, else explores toward it.

    The frontier cost is the geodesic distance to the frontier plus the straight-line distance
    from the frontier to the nearest true PVP. The truth is given when the oracle is built
    (:class:`ToldGoals`).
    """

    name = "oracle"

    def choose(self, decision: Decision) -> Choice:
        dist = decision.distance_m(self._pvps)
        if np.isfinite(dist).any():
            k = int(np.argmin(dist))
            return Choice(Subgoal.at(self._pvps[k], self._target_xy[k]), "approach target")
        frontiers = decision.frontiers
        if not frontiers:
            return NOTHING
        res = decision.resolution_m
        cost = []
        for f in frontiers:
            straight = np.sqrt(((self._pvps - f.goal) ** 2).sum(axis=1)).min() * res
            cost.append(f.distance_m + straight)
        return Choice(Subgoal.at(frontiers[int(np.argmin(cost))].goal))


@dataclass(frozen=True)
class OracleMapConfig:
    """The ``oracle-map`` headroom reference."""

    look_ahead_m: float = 1.0
    """On reaching a waypoint, face the true path this far beyond it [ours]."""
    limit_m: float = math.inf
    """Radius of the true geodesic field around the PVPs (m); the registry passes the protocol's
    :attr:`~alcon.sim.episodes.EpisodeConfig.goal_reach_m`."""


class OracleMap(ToldGoals):
    """[ours] The headroom reference: told the true map and the true PVP(s), it drives the true
    shortest path to the nearest PVP (after phase 1, like every planner).

    Its waypoints are cells of the true shortest path (on the true traversable grid, to the PVP
    nearest by geodesic distance), chosen so that the stepper's Dijkstra on the internal map drives
    that path: at each decision the subgoal is the farthest cell of the true path that the internal
    map reaches by a way just as short (the internal map drives only through cells it has seen, so
    the path's unseen part waits for later decisions). The stepper's way there is checked to be
    truly traversable, else the subgoal is cut before the first cell that is not. On reaching a
    waypoint the robot faces the path ahead; at the PVP it faces the landmark. Detected objects
    are no detour: it knows the truth. The truth is given when it is built: the episode, the true
    map and its traversable graph.
    """

    name = "oracle-map"
    goes_to_detected_targets = False

    def __init__(self, truth: EpisodeSpec, world: Grid, graph: GridGraph, config: OracleMapConfig = OracleMapConfig(),
                 goal_cells: NDArray[np.int64] | None = None):
        """``world`` is the true map and ``graph`` the graph of its traversable cells (the scene's);
        ``goal_cells`` as :class:`ToldGoals` has them."""
        super().__init__(truth, goal_cells)
        self._world = world
        self._graph = graph
        self.config = config
        self._field: GeodesicField | None = None

    def reset(self, obs: Observation, rng: np.random.Generator) -> None:
        super().reset(obs, rng)
        check_truth_matches(self._world, obs)
        self._field = self._graph.field(self._pvps, limit_m=self.config.limit_m)

    def choose(self, decision: Decision) -> Choice:
        assert self._field is not None, "reset() first"
        robot = decision.obs.cell
        path = self._field.path_from_source(robot)[::-1]  # robot ... nearest PVP
        if len(path) == 0:
            return NOTHING
        pvp = (int(path[-1, 0]), int(path[-1, 1]))
        look = self._target_xy[int(np.flatnonzero((self._pvps == pvp).all(axis=1))[0])]
        if len(path) == 1:
            return Choice(Subgoal(pvp, look), "approach target")
        along_m = self._field.distance_m[robot] - self._field.distance_m[path[:, 0], path[:, 1]]
        same = np.isclose(decision.distance_m(path), along_m, rtol=0.0, atol=1e-6)
        k = max(int(np.flatnonzero(same).max()), 1) if same.any() else 1
        route = decision.path_to(path[k])
        bad = np.flatnonzero(~self._graph.mask[route[:, 0], route[:, 1]]) if len(route) else np.zeros(0, np.int64)
        if len(bad):  # the internal map's way there is not the true one: stop before it leaves the truth
            cut = route[bad[0] - 1] if bad[0] > 1 else path[1]
            return Choice(Subgoal.at(cut, self._ahead(path, k)), "approach target")
        if k == len(path) - 1:
            return Choice(Subgoal(pvp, look), "approach target")
        return Choice(Subgoal.at(path[k], self._ahead(path, k)), "approach target")

    def _ahead(self, path: NDArray[np.int64], k: int) -> tuple[float, float]:
        """The point of the true path ``look_ahead_m`` beyond ``path[k]`` (or its end)."""
        j = min(len(path) - 1, k + max(1, int(round(self.config.look_ahead_m / self._world.resolution_m))))
        x, y = self._world.cell_to_world(path[j])
        return float(x), float(y)


class OracleUndrifted(OracleMap):
    """[ours] The ceiling of a perfect registration: told the true PVP(s) and the world as it was
    when the prior was made (SPEC §4.2), undrifted, it drives ``oracle-map``'s way on that world
    where the robot has not looked, and on the internal map where it has.

    So it is ``oracle-map`` without the change: a door closed since the prior is found by seeing
    it, and the way is planned again at every decision (a geodesic field over the whole map,
    a median of 11–15 ms a decision on LD-ALC floors). In an unchanged world it is ``oracle-map``. Between the
    two lies what a changed world costs a planner that knows everything the prior could tell it;
    between it and the planners, what registering the prior could still buy.
    """

    name = "oracle-undrifted"

    def __init__(self, truth: EpisodeSpec, world_then: Grid, radius_m: float, config: OracleMapConfig = OracleMapConfig(),
                 goal_cells: NDArray[np.int64] | None = None):
        """``world_then`` is the true map of the world the prior was made in; ``radius_m`` the robot's;
        ``goal_cells`` (in the world the robot runs in) as :class:`ToldGoals` has them."""
        placeholder = GridGraph.build(np.zeros((1, 1), bool), world_then.resolution_m)  # made at each decision
        super().__init__(truth, world_then, placeholder, config, goal_cells)
        self._radius_m = radius_m

    def reset(self, obs: Observation, rng: np.random.Generator) -> None:
        ToldGoals.reset(self, obs, rng)  # the world it is told is not the one the robot sees

    def choose(self, decision: Decision) -> Choice:
        internal = decision.obs.internal
        if self._world.shape != internal.shape:
            raise AlconError("oracle-undrifted: its map of the world then is not in the internal map's frame")
        known = np.where(internal.cells != UNKNOWN, internal.cells, self._world.cells)
        self._graph = GridGraph.build(traversable_mask(Grid(known, internal.frame), self._radius_m), decision.resolution_m)
        self._field = self._graph.field(self._pvps, limit_m=self.config.limit_m)
        return super().choose(decision)


def check_truth_matches(world: Grid, obs: Observation) -> None:
    """Refuse a true map that disagrees with what the robot has seen (every view writes the true
    cells, unknown ones as occupied): e.g. a map furnished with another seed than the run's."""
    rows, cols = obs.window
    seen = obs.internal.cells[rows, cols]
    known = seen != UNKNOWN
    if world.shape == obs.internal.shape:
        truth = world.cells[rows, cols]
        if np.array_equal(seen[known], np.where(truth == UNKNOWN, OCCUPIED, truth)[known]):
            return
    raise AlconError("oracle-map: its true map disagrees with what the robot sees (is the run's furnish seed the one "
                     "the planner was built with?)")
