"""Running LD-ALC episodes: the two-phase protocol and the per-episode record (SPEC §4, §5, §13).

Episode ``i`` of a benchmark is drawn from the stream ``default_rng([seed, i])``, so it is the
same for every planner, backend and worker. Within a run, the simulator's noise and the planner
each get their own stream (:meth:`~alcon.sim.episodes.EpisodeSpec.sim_rng`, ``planner_rng``).

Scenes are cached per process, bounded by bytes (:data:`SCENE_CACHE_BYTES`, :data:`SCENES`).
"""

from __future__ import annotations

import statistics
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from alcon.eval.metrics import soft_spl, spl
from alcon.eval.rows import EpisodeRow
from alcon.planners.base import Planner
from alcon.planners.episode import Trace, run_protocol
from alcon.planners.registry import PlannerSource, make_planner
from alcon.sim.changed import changed_scene
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, sample_episode
from alcon.sim.robot import RobotModel
from alcon.sim.scene import ByteLru, Scene
from alcon.sim.simulation import Simulation
from alcon.world.catalog import DEFAULT_FURNISH_SEED, is_generated, open_workspace

SAMPLE_ATTEMPTS: int = 50
"""Workspace draws per episode before the episode is skipped."""

SCENE_CACHE_BYTES: int = 256 * 2**20
"""Bytes of scenes a process keeps (:attr:`Scene.nbytes`, goal fields included), least recently
used dropped first. A building floor's scene holds 0.3 to 42 MiB (a KTH floor of 2.4 M cells:
21 MiB plus its goal field), all 21 shared floors about 230 MiB; a benchmark worker, whose
interpreter, torch and models take about 430 MiB, then peaks under 1 GB."""

SCENES: ByteLru[tuple[str, int | None, RobotModel], Scene] = ByteLru(SCENE_CACHE_BYTES, lambda scene: scene.nbytes)
"""The process's scenes by (workspace, furnish seed, robot); ``SCENES.nbytes`` is what they hold now."""


@dataclass(frozen=True)
class RunConfig:
    """What a benchmark run needs besides the planners."""

    workspaces: tuple[str, ...]
    """Workspace names (map YAML paths or ``procedural:<seed>``)."""
    seed: int = 0
    """Benchmark seed."""
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    """Episode protocol."""
    furnish_seed: int | None = DEFAULT_FURNISH_SEED
    """Seed of the furnish step for real maps; None turns furnishing off."""
    robot: RobotModel = field(default_factory=RobotModel)
    """The robot every episode runs: its radius sets the traversable cells of the scene, the
    planners' geometry and ℓ; its camera and detector the sensing (SPEC §2, §3)."""
    plugins: tuple[str, ...] = ()
    """Plugin modules whose planners the run may name (``--planner-module``; a file's absolute path
    or a module name, :func:`~alcon.planners.registry.plugin_source`): every process that runs the
    episodes registers them first (:func:`~alcon.planners.registry.register_modules`). None by default."""


def scene_for(name: str, furnish_seed: int | None, robot: RobotModel) -> Scene:
    """The scene of a workspace for ``robot``, from :data:`SCENES` (a building floor takes a second
    or more to open and prepare)."""
    return SCENES.get_or_make((name, furnish_seed, robot), lambda: Scene(open_workspace(name, furnish_seed), robot))


def episode_scene(spec: EpisodeSpec, episode: EpisodeConfig, furnish_seed: int | None, robot: RobotModel) -> Scene:
    """The scene of the world ``spec`` runs in: :func:`scene_for`'s, or the changed world's when
    the spec has a change (SPEC §4.2; :func:`~alcon.sim.changed.changed_scene`, cached there)."""
    scene = scene_for(spec.workspace, furnish_seed, robot)
    if spec.change is None:
        return scene
    return changed_scene(scene, spec, episode)[0]


def episode_simulation(
    spec: EpisodeSpec, episode: EpisodeConfig, furnish_seed: int | None, robot: RobotModel, rng: np.random.Generator
) -> Simulation:
    """The simulation of ``spec``: sensing, detection, success and distance to goal in the world it
    runs in (:func:`episode_scene`), the prior of the world it was sampled on."""
    prior_scene = scene_for(spec.workspace, furnish_seed, robot)
    return Simulation(episode_scene(spec, episode, furnish_seed, robot), spec, episode, rng, prior_scene=prior_scene)


def _draw_workspace(config: RunConfig, rng: np.random.Generator) -> str:
    return config.workspaces[int(rng.integers(len(config.workspaces)))]


def first_workspace(config: RunConfig, episode: int) -> str:
    """The workspace episode ``episode`` draws first: its own unless that map has no solvable
    episode (:func:`episode_spec` then draws again). Cheap: nothing is opened."""
    return _draw_workspace(config, np.random.default_rng([config.seed, episode]))


def episode_spec(config: RunConfig, episode: int) -> EpisodeSpec | None:
    """Episode ``episode`` of the run: a deterministic draw of workspace, target and start."""
    rng = np.random.default_rng([config.seed, episode])
    for _ in range(SAMPLE_ATTEMPTS):
        name = _draw_workspace(config, rng)
        spec = sample_episode(scene_for(name, config.furnish_seed, config.robot), config.episode, rng, episode, config.seed)
        if spec is not None:
            return spec
    warnings.warn(f"episode {episode}: no solvable episode in {SAMPLE_ATTEMPTS} draws; skipped", stacklevel=2)
    return None


def run_episode(
    config: RunConfig, spec: EpisodeSpec, planner: PlannerSource, trace: Trace | None = None
) -> EpisodeRow:
    """Run one planner on one episode; return its ``episodes.sqlite`` row.

    ``planner`` is a registered name, a fresh :class:`Planner`, or a factory of the episode's
    truth. The protocol is :func:`alcon.planners.episode.run_protocol`'s; ``trace`` sees each
    :class:`~alcon.planners.episode.Step`.
    """
    sim = episode_simulation(spec, config.episode, config.furnish_seed, config.robot, spec.sim_rng())
    if isinstance(planner, str):
        instance = make_planner(planner, truth=spec, episode=config.episode, furnish_seed=config.furnish_seed, robot=config.robot)
    elif isinstance(planner, Planner):
        instance = planner
    else:
        instance = planner(spec)
    times_ms = run_protocol(sim, instance, spec.planner_rng(), trace)
    dtg = sim.distance_to_goal_m()
    return episode_row(spec, instance.name, sim, dtg, times_ms, config.furnish_seed)


def episode_row(
    spec: EpisodeSpec, planner: str, sim: Simulation, dtg_m: float, times_ms: Sequence[float], furnish_seed: int | None
) -> EpisodeRow:
    """The row of SPEC §13. With ``furnish_seed``, ``open_workspace(workspace, furnish_seed)`` rebuilds
    the furnished map, from which l is recomputed exactly."""
    t0 = spec.targets[0]
    return EpisodeRow(
        episode=spec.episode,
        planner=planner,
        workspace=spec.workspace,
        seed=spec.seed,
        start_x=spec.start_xy[0],
        start_y=spec.start_xy[1],
        start_yaw=spec.start_yaw,
        target_id=t0.object_id,
        target_label=t0.label,
        target_x=t0.target_xy[0],
        target_y=t0.target_xy[1],
        target_size_x=t0.target_size_xy[0],
        target_size_y=t0.target_size_xy[1],
        furnish_seed=None if is_generated(spec.workspace) else furnish_seed,
        pvp_x=t0.pvp_xy[0],
        pvp_y=t0.pvp_xy[1],
        k_m=t0.k_m,
        pred_x=t0.pred_xy[0],
        pred_y=t0.pred_xy[1],
        prior_failed=int(any(t.prior_failed for t in spec.targets)),
        n_targets=len(spec.targets),
        shortest_m=spec.shortest_m,
        path_m=sim.path_m,
        success=int(sim.success),
        spl=spl(sim.success, spec.shortest_m, sim.path_m),
        soft_spl=soft_spl(dtg_m, spec.shortest_m, sim.path_m),
        dtg_m=dtg_m,
        decisions=sim.decisions,
        decision_ms_median=statistics.median(times_ms) if times_ms else 0.0,
        prior_model=spec.prior_model,
        travel_m=None if spec.traversal is None else spec.traversal.travel_m,
        pvp_error_m=spec.pvp_error_m,
        doors_closed=0 if spec.change is None else spec.change.n_doors_closed,
        objects_moved=0 if spec.change is None else spec.change.n_objects_moved,
        candidates_blocked=0 if spec.change is None else spec.change.n_candidates_blocked,
    )
