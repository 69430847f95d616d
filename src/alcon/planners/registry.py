"""Planner names and their factories: the one place that knows every planner (SPEC §7).

:data:`PLANNERS` maps each name to a factory; a variant is the same factory with keywords bound,
e.g. ``alcon:linear`` is ``alcon`` with ``rule="linear"``; ``alcon`` itself is the calibrated
inverse-variance rule (``alcon:inverse-variance``, falling back to ``linear`` without a usable
calibration). Every factory takes the episode's truth (which only the oracles read), its protocol
(whose K range sets the fusion's K_max) and the run's furnish seed (with which ``oracle-map`` opens
the true map of a real workspace). The semantic and learned planners are imported only when
built, so the geometric ones run without the ``[semantic]`` and ``[learn]`` extras.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Protocol

from alcon.errors import AlconError
from alcon.learning.fusion import RULES
from alcon.planners.base import Planner
from alcon.planners.geometric import NearestFrontier, Oracle, OracleMap, OracleMapConfig, RandomFrontier
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec
from alcon.sim.scene import ByteLru, array_bytes
from alcon.world.geodesic import GridGraph
from alcon.world.grid import Grid

DEFAULT_FURNISH_SEED: int | None = 0
"""The furnish seed of a benchmark run unless told otherwise (``RunConfig.furnish_seed``)."""
TRUE_GRAPH_CACHE_BYTES: int = 64 * 2**20
"""Bytes of true maps and graphs kept per process for ``oracle-map``, least recently used dropped
first: a map's grid plus its graph (the traversable mask), 2 bytes a cell, about 5 MB for the
largest KTH floor."""


class PlannerFactory(Protocol):
    def __call__(self, *, truth: EpisodeSpec | None, episode: EpisodeConfig, furnish_seed: int | None) -> Planner: ...


def _rf(*, truth: EpisodeSpec | None, episode: EpisodeConfig, furnish_seed: int | None) -> Planner:
    return RandomFrontier()


def _nf(*, truth: EpisodeSpec | None, episode: EpisodeConfig, furnish_seed: int | None) -> Planner:
    return NearestFrontier()


def _oracle(*, truth: EpisodeSpec | None, episode: EpisodeConfig, furnish_seed: int | None) -> Planner:
    if truth is None:
        raise AlconError("the oracle planner needs the episode's truth")
    return Oracle(truth)


def _true_graph_bytes(entry: tuple[Grid, GridGraph]) -> int:
    grid, graph = entry
    return int(grid.cells.nbytes) + array_bytes(graph)


TRUE_GRAPHS: ByteLru[tuple[str, int | None], tuple[Grid, GridGraph]] = ByteLru(TRUE_GRAPH_CACHE_BYTES, _true_graph_bytes)
"""The process's true maps and graphs by (workspace, furnish seed), for :func:`true_graph`."""


def true_graph(workspace: str, furnish_seed: int | None) -> tuple[Grid, GridGraph]:
    """The true map of a workspace and the graph of its traversable cells, as the simulator's
    scene has them (opened as the run opens it: :func:`~alcon.world.catalog.open_workspace`);
    cached in :data:`TRUE_GRAPHS`."""
    from alcon.sim.scene import Scene
    from alcon.world.catalog import open_workspace

    def make() -> tuple[Grid, GridGraph]:
        scene = Scene(open_workspace(workspace, furnish_seed))
        return scene.grid, scene.graph

    return TRUE_GRAPHS.get_or_make((workspace, furnish_seed), make)


def _oracle_map(*, truth: EpisodeSpec | None, episode: EpisodeConfig, furnish_seed: int | None) -> Planner:
    if truth is None:
        raise AlconError("the oracle-map planner needs the episode's truth")
    world, graph = true_graph(truth.workspace, furnish_seed)
    limit_m = episode.max_start_distance_m + episode.max_path_m + 10.0
    return OracleMap(truth, world, graph, OracleMapConfig(limit_m=limit_m))


def _tfp(*, truth: EpisodeSpec | None, episode: EpisodeConfig, furnish_seed: int | None) -> Planner:
    from alcon.planners.tfp import TrainingFreePlanner

    return TrainingFreePlanner()


def _on(*, truth: EpisodeSpec | None, episode: EpisodeConfig, furnish_seed: int | None) -> Planner:
    from alcon.planners.learned import LearnedOn

    return LearnedOn()


def _alc(*, truth: EpisodeSpec | None, episode: EpisodeConfig, furnish_seed: int | None) -> Planner:
    from alcon.planners.learned import LearnedAlc

    return LearnedAlc()


def _alcon(*, truth: EpisodeSpec | None, episode: EpisodeConfig, furnish_seed: int | None, rule: str | None = None) -> Planner:
    from alcon.learning.fusion import FusionConfig
    from alcon.planners.learned import Alcon

    if rule is None:
        return Alcon(fusion=FusionConfig(k_max_m=episode.k_max_m))
    return Alcon(fusion=FusionConfig(rule=rule, k_max_m=episode.k_max_m), name=f"alcon:{rule}")  # type: ignore[arg-type]


def _alcon_plus(*, truth: EpisodeSpec | None, episode: EpisodeConfig, furnish_seed: int | None) -> Planner:
    from alcon.planners.belief import BeliefPlanner
    from alcon.planners.learned import LearnedOn

    on = LearnedOn()
    return BeliefPlanner(fallback=on, score_fn=on.tfp.scores)


PLANNER_NAMES: tuple[str, ...] = ("rf", "nf", "tfp", "on", "alc", "alcon", "alcon+", "oracle", "oracle-map")
"""Every planner, in report order."""

RULE_VARIANTS: tuple[str, ...] = tuple(f"alcon:{rule}" for rule in RULES)
"""``alcon`` with an explicit w_ALC rule, e.g. ``alcon:linear`` (the K sweep compares them)."""

CALIBRATED: tuple[str, ...] = ("alcon", "alcon:inverse-variance")
"""The planners whose w_ALC rule reads the shipped calibration."""

PLANNERS: dict[str, PlannerFactory] = {
    "rf": _rf,
    "nf": _nf,
    "tfp": _tfp,
    "on": _on,
    "alc": _alc,
    "alcon": _alcon,
    "alcon+": _alcon_plus,
    "oracle": _oracle,
    "oracle-map": _oracle_map,
    **{f"alcon:{rule}": partial(_alcon, rule=rule) for rule in RULES},
}
"""Name -> factory, for every planner and variant."""

PlannerSource = str | Planner | Callable[[EpisodeSpec], Planner]
"""What an episode runs: a registered name, a planner instance, or a factory of the episode's truth."""


def _unknown(name: str) -> AlconError:
    return AlconError(f"unknown planner '{name}'; choose from {', '.join(PLANNER_NAMES + RULE_VARIANTS)}")


def make_planner(
    name: str, *, truth: EpisodeSpec | None = None, episode: EpisodeConfig | None = None,
    furnish_seed: int | None = DEFAULT_FURNISH_SEED,
) -> Planner:
    """A fresh planner for ``name``; unknown names are refused with the list of known ones.

    ``furnish_seed`` must be the run's (``oracle-map`` opens the true map with it; it refuses a map
    that disagrees with what the robot sees).
    """
    factory = PLANNERS.get(name)
    if factory is None:
        raise _unknown(name)
    return factory(truth=truth, episode=episode if episode is not None else EpisodeConfig(), furnish_seed=furnish_seed)


def parse_planners(text: str) -> tuple[str, ...]:
    """Split a comma-separated list, check every name, keep the given order without repeats."""
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise AlconError("--planners is empty")
    for n in names:
        if n not in PLANNERS:
            raise _unknown(n)
    return names
