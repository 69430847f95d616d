"""Planners that use geometry alone: ``rf``, ``nf`` and ``oracle`` (SPEC §7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from alcon.planners.base import NOTHING, Choice, Planner
from alcon.planning.decision import Decision, Subgoal
from alcon.sim.episodes import EpisodeSpec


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


class Oracle(Planner):
    """[ours] Told the true PVP (K = 0): goes there once reachable, else explores toward it.

    The frontier cost is the geodesic distance to the frontier plus the straight-line distance
    from the frontier to the nearest true PVP. The truth is given when the oracle is built.
    """

    name = "oracle"

    def __init__(self, truth: EpisodeSpec):
        self._pvps = np.array([t.pvp_cell for t in truth.targets], dtype=np.int64)
        # Face the point of the landmark's box nearest the PVP: a 40 degree view centred there sees it.
        self._target_xy = []
        for t in truth.targets:
            (cx, cy), (sx, sy) = t.target_xy, t.target_size_xy
            px, py = t.pvp_xy
            self._target_xy.append((min(max(px, cx - sx / 2), cx + sx / 2), min(max(py, cy - sy / 2), cy + sy / 2)))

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
