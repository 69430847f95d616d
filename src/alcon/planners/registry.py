"""Planner names and their factories: the one place that knows every planner (SPEC §7).

:data:`PLANNERS` maps each name to its :class:`PlannerEntry`: a factory, the planner's class (whose
class attributes declare what it needs) and whether a default run includes it. A variant is the
same factory with keywords bound, e.g. ``alcon:linear`` is ``alcon`` with ``rule="linear"``;
``alcon`` itself is the calibrated inverse-variance rule (``alcon:inverse-variance``, falling back
to ``linear`` without a usable calibration). Every factory is given the robot model the planner
plans for, the episode protocol (whose K range sets the fusion's K_max) and the run's furnish seed
(with which ``oracle-map`` opens the true map of a real workspace); the episode's truth reaches
only the classes that declare ``needs_truth`` (the oracles). The semantic and learned planners are
imported only when built, so the geometric ones run without the ``[semantic]`` and ``[learn]`` extras.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Protocol

from alcon.errors import AlconError
from alcon.learning.fusion import RULES, Rule
from alcon.planners.base import Planner
from alcon.planners.geometric import NearestFrontier, Oracle, OracleMap, OracleMapConfig, RandomFrontier
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec
from alcon.sim.robot import RobotModel
from alcon.sim.scene import ByteLru, array_bytes
from alcon.world.catalog import DEFAULT_FURNISH_SEED
from alcon.world.geodesic import GridGraph
from alcon.world.grid import Grid

TRUE_GRAPH_CACHE_BYTES: int = 64 * 2**20
"""Bytes of true maps and graphs kept per process for ``oracle-map``, least recently used dropped
first: a map's grid plus its graph (the traversable mask), 2 bytes a cell, about 5 MB for the
largest KTH floor."""


class PlannerFactory(Protocol):
    """Builds a planner from what the run offers: the robot model every planner is built for, the
    episode protocol, the run's furnish seed, and the episode's truth, which is passed only to a
    planner class that declares :attr:`~alcon.planners.base.Planner.needs_truth`."""

    def __call__(self, *, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner: ...


@dataclass(frozen=True)
class PlannerEntry:
    """One registered planner: how to build it and what it declares."""

    factory: PlannerFactory
    """Builds a fresh planner."""
    planner_class: Callable[[], type[Planner]]
    """The planner's class, imported when asked (the semantic and learned ones need extras); its
    class attributes declare its capabilities (``needs_truth``)."""
    default: bool = True
    """Whether a run without ``--planners`` includes it (the w_ALC rule variants do not)."""


def _rf(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    return RandomFrontier()


def _nf(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    return NearestFrontier()


def _oracle(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    assert truth is not None  # make_planner refuses a planner that needs the truth without it
    return Oracle(truth)


def _true_graph_bytes(entry: tuple[Grid, GridGraph]) -> int:
    grid, graph = entry
    return int(grid.cells.nbytes) + array_bytes(graph)


TRUE_GRAPHS: ByteLru[tuple[str, int | None, RobotModel], tuple[Grid, GridGraph]] = ByteLru(TRUE_GRAPH_CACHE_BYTES, _true_graph_bytes)
"""The process's true maps and graphs by (workspace, furnish seed, robot), for :func:`true_graph`."""


def true_graph(workspace: str, furnish_seed: int | None, robot: RobotModel) -> tuple[Grid, GridGraph]:
    """The true map of a workspace and the graph of the cells ``robot`` can traverse, as the
    simulator's scene has them (opened as the run opens it: :func:`~alcon.world.catalog.open_workspace`);
    cached in :data:`TRUE_GRAPHS`."""
    from alcon.sim.scene import Scene
    from alcon.world.catalog import open_workspace

    def make() -> tuple[Grid, GridGraph]:
        scene = Scene(open_workspace(workspace, furnish_seed), robot)
        return scene.grid, scene.graph

    return TRUE_GRAPHS.get_or_make((workspace, furnish_seed, robot), make)


def _oracle_map(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    assert truth is not None  # make_planner refuses a planner that needs the truth without it
    world, graph = true_graph(truth.workspace, furnish_seed, robot)
    return OracleMap(truth, world, graph, OracleMapConfig(limit_m=episode.goal_reach_m))


def _tfp(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    from alcon.planners.tfp import TrainingFreePlanner

    return TrainingFreePlanner()


def _on(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    from alcon.planners.learned import LearnedOn

    return LearnedOn()


def _alc(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    from alcon.planners.learned import LearnedAlc

    return LearnedAlc()


def _alcon(
    *, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None, rule: Rule | None = None
) -> Planner:
    from alcon.learning.fusion import FusionConfig
    from alcon.planners.learned import Alcon

    if rule is None:
        return Alcon(fusion=FusionConfig(k_max_m=episode.k_max_m))
    return Alcon(fusion=FusionConfig(rule=rule, k_max_m=episode.k_max_m), name=f"alcon:{rule}")


def _alcon_plus(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    from alcon.planners.belief import BeliefPlanner
    from alcon.planners.learned import LearnedOn
    from alcon.planners.tfp import TrainingFreePlanner

    tfp = TrainingFreePlanner()  # one TFP: its scores are alcon+'s likelihood and f_ON's input alike
    return BeliefPlanner(fallback=LearnedOn(tfp=tfp), score_fn=tfp.scores, robot=robot)


def _tfp_class() -> type[Planner]:
    from alcon.planners.tfp import TrainingFreePlanner

    return TrainingFreePlanner


def _on_class() -> type[Planner]:
    from alcon.planners.learned import LearnedOn

    return LearnedOn


def _alc_class() -> type[Planner]:
    from alcon.planners.learned import LearnedAlc

    return LearnedAlc


def _alcon_class() -> type[Planner]:
    from alcon.planners.learned import Alcon

    return Alcon


def _belief_class() -> type[Planner]:
    from alcon.planners.belief import BeliefPlanner

    return BeliefPlanner


PLANNERS: dict[str, PlannerEntry] = {
    "rf": PlannerEntry(_rf, lambda: RandomFrontier),
    "nf": PlannerEntry(_nf, lambda: NearestFrontier),
    "tfp": PlannerEntry(_tfp, _tfp_class),
    "on": PlannerEntry(_on, _on_class),
    "alc": PlannerEntry(_alc, _alc_class),
    "alcon": PlannerEntry(_alcon, _alcon_class),
    "alcon+": PlannerEntry(_alcon_plus, _belief_class),
    "oracle": PlannerEntry(_oracle, lambda: Oracle),
    "oracle-map": PlannerEntry(_oracle_map, lambda: OracleMap),
    **{f"alcon:{rule}": PlannerEntry(partial(_alcon, rule=rule), _alcon_class, default=False) for rule in RULES},
}
"""Every planner and variant, in report order: the one list of planners."""

PLANNER_NAMES: tuple[str, ...] = tuple(name for name, entry in PLANNERS.items() if entry.default)
"""The planners a run without ``--planners`` includes, in report order."""

RULE_VARIANTS: tuple[str, ...] = tuple(f"alcon:{rule}" for rule in RULES)
"""``alcon`` with an explicit w_ALC rule, e.g. ``alcon:linear`` (the K sweep compares them)."""

CALIBRATED: tuple[str, ...] = ("alcon", "alcon:inverse-variance")
"""The planners whose w_ALC rule reads the shipped calibration."""

PlannerSource = str | Planner | Callable[[EpisodeSpec], Planner]
"""What an episode runs: a registered name, a planner instance, or a factory of the episode's truth."""


def _entry(name: str) -> PlannerEntry:
    entry = PLANNERS.get(name) if isinstance(name, str) else None
    if entry is None:
        raise AlconError(f"unknown planner '{name}'; choose from {', '.join(PLANNERS)}")
    return entry


def needs_truth(name: str) -> bool:
    """Whether the planner ``name`` declares that it needs the episode's truth (the oracles);
    unknown names are refused with the list of known ones."""
    return _entry(name).planner_class().needs_truth


def make_planner(
    name: str, *, truth: EpisodeSpec | None = None, episode: EpisodeConfig | None = None,
    furnish_seed: int | None = DEFAULT_FURNISH_SEED, robot: RobotModel = RobotModel(),
) -> Planner:
    """A fresh planner for ``name``, built for ``robot``; unknown names are refused with the list
    of known ones. ``truth`` reaches only a planner that declares it needs it, and such a planner
    is refused without it.

    ``furnish_seed`` must be the run's (``oracle-map`` opens the true map with it; it refuses a map
    that disagrees with what the robot sees).
    """
    entry = _entry(name)
    wants_truth = entry.planner_class().needs_truth
    if wants_truth and truth is None:
        raise AlconError(f"the {name} planner needs the episode's truth")
    return entry.factory(robot=robot, episode=episode if episode is not None else EpisodeConfig(), furnish_seed=furnish_seed,
                         truth=truth if wants_truth else None)


def parse_planners(text: str) -> tuple[str, ...]:
    """Split a comma-separated list, check every name, keep the given order without repeats."""
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise AlconError("--planners is empty")
    for n in names:
        _entry(n)
    return names
