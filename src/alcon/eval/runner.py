"""Running LD-ALC episodes: the two-phase protocol and the per-episode record (SPEC §4, §5, §13).

Episode ``i`` of a benchmark is drawn from the stream ``default_rng([seed, i])``, so it is the
same for every planner, backend and worker. Within a run, the simulator's noise and the planner
each get their own stream, ``[seed, i, 1]`` and ``[seed, i, 2]``.
"""

from __future__ import annotations

import statistics
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from alcon.eval.metrics import soft_spl, spl
from alcon.eval.planners import make_planner
from alcon.planning.decision import Decision, Subgoal
from alcon.planning.geometric import RandomFrontier
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, sample_episode
from alcon.sim.scene import Scene
from alcon.sim.simulation import Simulation
from alcon.world.catalog import open_workspace

SAMPLE_ATTEMPTS: int = 50
"""Workspace draws per episode before the episode is skipped."""

Trace = Callable[[Simulation, Decision, Subgoal | None], None]


@dataclass(frozen=True)
class RunConfig:
    """What a benchmark run needs besides the planners."""

    workspaces: tuple[str, ...]
    """Workspace names (map YAML paths or ``procedural:<seed>``)."""
    seed: int = 0
    """Benchmark seed."""
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    """Episode protocol."""
    furnish_seed: int | None = 0
    """Seed of the furnish step for real maps; None turns furnishing off."""


@lru_cache(maxsize=32)
def scene_for(name: str, furnish_seed: int | None) -> Scene:
    """Scenes are cached per process: a building floor takes seconds to prepare (about 0.2 GB each)."""
    return Scene(open_workspace(name, furnish_seed))


def episode_spec(config: RunConfig, episode: int) -> EpisodeSpec | None:
    """Episode ``episode`` of the run: a deterministic draw of workspace, target and start."""
    rng = np.random.default_rng([config.seed, episode])
    for _ in range(SAMPLE_ATTEMPTS):
        name = config.workspaces[int(rng.integers(len(config.workspaces)))]
        spec = sample_episode(scene_for(name, config.furnish_seed), config.episode, rng, episode, config.seed)
        if spec is not None:
            return spec
    warnings.warn(f"episode {episode}: no solvable episode in {SAMPLE_ATTEMPTS} draws; skipped", stacklevel=2)
    return None


def run_episode(
    config: RunConfig, spec: EpisodeSpec, planner_name: str, trace: Trace | None = None
) -> dict[str, object]:
    """Run one planner on one episode; return its ``episodes.sqlite`` row."""
    scene = scene_for(spec.workspace, config.furnish_seed)
    ep = config.episode
    sim = Simulation(scene, spec, ep, np.random.default_rng([spec.seed, spec.episode, 1]))
    planner_rng = np.random.default_rng([spec.seed, spec.episode, 2])
    planner = make_planner(planner_name)
    warmup = RandomFrontier()
    sim.scan()
    first = sim.observation()
    planner.reset(first, planner_rng, truth=spec)
    warmup.reset(first, planner_rng)
    times_ms: list[float] = []
    subgoals: list[tuple[int, int]] = []
    reached: dict[tuple[int, int], int] = {}
    idle = 0
    while not sim.done:
        t0 = time.perf_counter()
        decision = Decision(sim.observation(), blacklist=subgoals)
        active = warmup if sim.decisions < ep.rf_decisions else planner
        goal = active.plan(decision)
        times_ms.append((time.perf_counter() - t0) * 1e3)
        if trace is not None:
            trace(sim, decision, goal)
        sim.decisions += 1
        path = decision.path_to(goal.cell) if goal is not None else np.zeros((0, 2), np.int64)
        if len(path) <= 1:
            # Nothing reachable to do: look around once; twice in a row ends the episode.
            idle += 1
            if idle >= 2:
                break
            sim.scan()
            if goal is not None:
                subgoals.append(goal.cell)
            continue
        idle = 0
        sim.follow(path)
        if sim.done:
            break
        if abs(sim.cell[0] - goal.cell[0]) + abs(sim.cell[1] - goal.cell[1]) <= 2:
            # Reached. A frontier that stays open after a second visit is given up on.
            reached[goal.cell] = reached.get(goal.cell, 0) + 1
            if reached[goal.cell] >= 2:
                subgoals.append(goal.cell)
        look = goal.look_at_xy
        if look is not None:
            xy = sim.world_xy
            sim.turn_to(float(np.arctan2(look[1] - xy[1], look[0] - xy[0])))
        else:
            yaw = decision.unknown_side_yaw(goal.cell)
            if yaw is not None:
                sim.turn_to(yaw)
            if reached.get(goal.cell, 0) >= 1 and decision.unknown_side_yaw(goal.cell) is not None:
                sim.scan()  # the frontier's far side was not covered by one view
    if trace is not None:
        trace(sim, Decision(sim.observation(), blacklist=subgoals), None)
    dtg = float(scene.goal_field(spec.object_ids).distance_m[sim.cell])
    if sim.success:
        dtg = 0.0
    return episode_row(spec, planner_name, sim, dtg, times_ms, config.furnish_seed)


def episode_row(
    spec: EpisodeSpec, planner: str, sim: Simulation, dtg_m: float, times_ms: Sequence[float], furnish_seed: int | None
) -> dict[str, object]:
    """The row of SPEC §13. With ``furnish_seed``, ``open_workspace(workspace, furnish_seed)`` rebuilds
    the furnished map, from which l is recomputed exactly."""
    t0 = spec.targets[0]
    return {
        "episode": spec.episode,
        "planner": planner,
        "workspace": spec.workspace,
        "seed": spec.seed,
        "start_x": spec.start_xy[0],
        "start_y": spec.start_xy[1],
        "start_yaw": spec.start_yaw,
        "target_id": t0.object_id,
        "target_label": t0.label,
        "target_x": t0.target_xy[0],
        "target_y": t0.target_xy[1],
        "target_size_x": t0.target_size_xy[0],
        "target_size_y": t0.target_size_xy[1],
        "furnish_seed": None if spec.workspace.startswith("procedural:") else furnish_seed,
        "pvp_x": t0.pvp_xy[0],
        "pvp_y": t0.pvp_xy[1],
        "k_m": t0.k_m,
        "pred_x": t0.pred_xy[0],
        "pred_y": t0.pred_xy[1],
        "prior_failed": int(any(t.prior_failed for t in spec.targets)),
        "n_targets": len(spec.targets),
        "shortest_m": spec.shortest_m,
        "path_m": sim.path_m,
        "success": int(sim.success),
        "spl": spl(sim.success, spec.shortest_m, sim.path_m),
        "soft_spl": soft_spl(dtg_m, spec.shortest_m, sim.path_m),
        "dtg_m": dtg_m,
        "decisions": sim.decisions,
        "decision_ms_median": statistics.median(times_ms) if times_ms else 0.0,
    }
