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

Planners may come from outside the package [beyond] (``docs/planners.md``):

* :func:`register_module` imports a plugin module, a ``FILE.py`` or an importable ``package.module``
  (``--planner-module``), and registers every :class:`~alcon.planners.base.Planner` subclass it
  defines under its ``name``, built by :meth:`Planner.build <alcon.planners.base.Planner.build>`.
  A run names its plugin modules in :attr:`RunConfig.plugins <alcon.eval.runner.RunConfig.plugins>`,
  so that every worker registers them before it builds a planner;
* an installed package declares its planners in the entry-point group :data:`ENTRY_POINT_GROUP`:
  the entry point's name is the planner's, its object the planner class or a module of them. An
  entry point is loaded when its name is asked for and is not registered yet.

Plugin planners are never part of a default run, and no name of a shipped planner can be taken.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import re
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import partial
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError
from alcon.learning.fusion import RULES, Rule
from alcon.planners.base import Planner
from alcon.planners.geometric import NearestFrontier, Oracle, OracleMap, OracleMapConfig, OracleUndrifted, RandomFrontier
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
    return Oracle(truth, _changed_goal_cells(truth, episode, furnish_seed, robot))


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


ChangedTruth = tuple[Grid, GridGraph, NDArray[np.int64]]
"""A changed world's true map, its traversable graph and the oracles' goal cells."""

CHANGED_TRUTHS: ByteLru[tuple[object, ...], ChangedTruth] = ByteLru(
    TRUE_GRAPH_CACHE_BYTES, lambda entry: _true_graph_bytes(entry[:2]) + int(entry[2].nbytes)
)
"""The changed worlds' truths (SPEC §4.2) by (workspace, furnish seed, robot, seed, episode, start,
targets, change, goal reach), for :func:`changed_truth`."""


def changed_truth(truth: EpisodeSpec, episode: EpisodeConfig, furnish_seed: int | None, robot: RobotModel) -> ChangedTruth:
    """The map and traversable graph of the world a changed episode runs in, as the simulator's
    changed scene has them (:func:`~alcon.sim.changed.build_changed_scene`), and the cells the
    oracles drive to there (:func:`~alcon.sim.changed.oracle_goal_cells`); cached in
    :data:`CHANGED_TRUTHS`."""
    from alcon.sim.changed import build_changed_scene, oracle_goal_cells
    from alcon.sim.scene import Scene
    from alcon.world.catalog import open_workspace

    def make() -> ChangedTruth:
        scene, _ = build_changed_scene(Scene(open_workspace(truth.workspace, furnish_seed), robot), truth, episode)
        return scene.grid, scene.graph, oracle_goal_cells(scene, truth, episode.goal_reach_m)

    key = (truth.workspace, furnish_seed, robot, truth.seed, truth.episode, truth.start_cell, tuple(truth.object_ids),
           episode.change, episode.goal_reach_m)
    return CHANGED_TRUTHS.get_or_make(key, make)


def _changed_goal_cells(
    truth: EpisodeSpec, episode: EpisodeConfig, furnish_seed: int | None, robot: RobotModel
) -> NDArray[np.int64] | None:
    """The oracles' goal cells in a changed world (:func:`changed_truth`); None in the prior's world (the PVPs)."""
    return None if truth.change is None else changed_truth(truth, episode, furnish_seed, robot)[2]


def _oracle_map(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    assert truth is not None  # make_planner refuses a planner that needs the truth without it
    config = OracleMapConfig(limit_m=episode.goal_reach_m)
    if truth.change is None:
        return OracleMap(truth, *true_graph(truth.workspace, furnish_seed, robot), config)
    world, graph, goals = changed_truth(truth, episode, furnish_seed, robot)
    return OracleMap(truth, world, graph, config, goals)


def _oracle_undrifted(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    assert truth is not None
    world_then, _ = true_graph(truth.workspace, furnish_seed, robot)  # the world the prior was made in (SPEC §4.2)
    return OracleUndrifted(truth, world_then, robot.radius_m, OracleMapConfig(limit_m=episode.goal_reach_m),
                           _changed_goal_cells(truth, episode, furnish_seed, robot))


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


def _alcon_plus_reg(*, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None, truth: EpisodeSpec | None) -> Planner:
    from alcon.planners.learned import LearnedOn
    from alcon.planners.registered import RegisteredBeliefPlanner
    from alcon.planners.tfp import TrainingFreePlanner

    tfp = TrainingFreePlanner()  # as alcon+: one TFP for the likelihood and f_ON's input
    return RegisteredBeliefPlanner(fallback=LearnedOn(tfp=tfp), score_fn=tfp.scores, robot=robot)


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


def _registered_class() -> type[Planner]:
    from alcon.planners.registered import RegisteredBeliefPlanner

    return RegisteredBeliefPlanner


PLANNERS: dict[str, PlannerEntry] = {
    "rf": PlannerEntry(_rf, lambda: RandomFrontier),
    "nf": PlannerEntry(_nf, lambda: NearestFrontier),
    "tfp": PlannerEntry(_tfp, _tfp_class),
    "on": PlannerEntry(_on, _on_class),
    "alc": PlannerEntry(_alc, _alc_class),
    "alcon": PlannerEntry(_alcon, _alcon_class),
    "alcon+": PlannerEntry(_alcon_plus, _belief_class),
    "alcon+reg": PlannerEntry(_alcon_plus_reg, _registered_class, default=False),
    "oracle": PlannerEntry(_oracle, lambda: Oracle),
    "oracle-map": PlannerEntry(_oracle_map, lambda: OracleMap),
    "oracle-undrifted": PlannerEntry(_oracle_undrifted, lambda: OracleUndrifted, default=False),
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


SHIPPED: frozenset[str] = frozenset(PLANNERS)
"""The names of the package's own planners, which no plugin may take."""

ENTRY_POINT_GROUP: str = "alcon.planners"
"""The entry-point group in which an installed package declares its planners."""

_MODULES: dict[str, tuple[str, ...]] = {}
"""The plugin modules registered in this process (by :func:`plugin_source`) and the names they gave."""


def _installed(name: str | None = None) -> list[metadata.EntryPoint]:
    """The installed ``alcon.planners`` entry points, or those named ``name``."""
    found = metadata.entry_points(group=ENTRY_POINT_GROUP)
    return [ep for ep in found if name is None or ep.name == name]


def known_names() -> tuple[str, ...]:
    """Every registered name, then the installed entry points not loaded yet."""
    return (*PLANNERS, *dict.fromkeys(ep.name for ep in _installed() if ep.name not in PLANNERS))


def _plugin(cls: type[Planner], *, robot: RobotModel, episode: EpisodeConfig, furnish_seed: int | None,
            truth: EpisodeSpec | None) -> Planner:
    planner = cls.build(robot=robot, episode=episode, truth=truth)
    if not isinstance(planner, cls) or planner.name != cls.name:
        raise AlconError(f"{cls.__qualname__}.build must return a {cls.__qualname__} named '{cls.name}', "
                         f"got {type(planner).__name__} named {getattr(planner, 'name', None)!r}")
    return planner


def _class_of(cls: type[Planner]) -> Callable[[], type[Planner]]:
    return lambda: cls


def _defined_planners(module: ModuleType) -> list[type[Planner]]:
    """The concrete :class:`Planner` subclasses ``module`` defines (not those it imports)."""
    return [c for c in vars(module).values()
            if isinstance(c, type) and issubclass(c, Planner) and c.__module__ == module.__name__ and not inspect.isabstract(c)]


def _checked(classes: list[type[Planner]], source: str) -> list[type[Planner]]:
    """``classes``, refused unless there is one at least and each declares its own name."""
    if not classes:
        raise AlconError("defines no planner: a plugin module defines a subclass of alcon.planners.base.Planner "
                         "with a name and a choose method", source=source)
    for c in classes:
        name = vars(c).get("name")
        if not isinstance(name, str) or not name.strip() or name != name.strip() or "," in name:
            raise AlconError(f"planner class {c.__qualname__} needs a name of its own: a class attribute such as "
                             f"name = 'my-planner' (no commas or surrounding spaces), got {name!r}", source=source)
    return classes


def _register(classes: list[type[Planner]], source: str) -> tuple[str, ...]:
    """Register ``classes`` under their names, all or none; a name that is taken is refused."""
    names = [c.name for c in classes]
    for c in classes:
        if c.name in SHIPPED:
            raise AlconError(f"planner class {c.__qualname__} is named '{c.name}', the name of a shipped planner; "
                             "give it another name", source=source)
        held = PLANNERS.get(c.name)
        if (held is not None and held.planner_class() is not c) or names.count(c.name) > 1:
            raise AlconError(f"planner class {c.__qualname__} is named '{c.name}', a name another plugin class already has; "
                             "give it another name", source=source)
    for c in classes:
        PLANNERS.setdefault(c.name, PlannerEntry(partial(_plugin, c), _class_of(c), default=False))
    return tuple(names)


def plugin_source(spec: str) -> str:
    """A plugin module as a run records it: a file (a path ending in ``.py``, or any existing file)
    as its absolute path, so that workers in other folders find it; else a module name, as given."""
    text = str(spec).strip()
    if not text:
        raise AlconError("--planner-module is empty: give a FILE.py or a package.module")
    path = Path(text).expanduser()
    if text.endswith(".py") or path.is_file():
        if not path.is_file():
            raise AlconError("no such planner module file", source=text)
        return str(path.resolve())
    return text


def _import_file(path: str) -> ModuleType:
    """Import the file ``path`` as a module of its own: a name made of its stem and its path, so that
    every process gives one file the same name and a script is not re-run as ``__main__``."""
    stem = re.sub(r"\W", "_", Path(path).stem)
    name = f"alcon_plugin_{stem}_{hashlib.sha1(path.encode()).hexdigest()[:10]}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise AlconError("cannot be imported as a Python module: name a .py file", source=path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # before it runs, as an import does: its dataclasses and pickles look it up
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def register_module(spec: str) -> tuple[str, ...]:
    """Import the plugin module ``spec`` (``FILE.py`` or ``package.module``, :func:`plugin_source`)
    and register the planners it defines (:data:`PLANNERS`, not in the default set); returns their
    names. Once per process: a second call returns the same names. A module that does not import,
    defines no planner, or names one as a shipped planner or another plugin's is refused."""
    source = plugin_source(spec)
    if source in _MODULES:
        return _MODULES[source]
    try:
        module = _import_file(source) if Path(source).is_absolute() else importlib.import_module(source)
    except ModuleNotFoundError as err:
        if err.name is not None and (source == err.name or source.startswith(err.name + ".")):
            raise AlconError("no such planner module: give a FILE.py, or a package.module importable here", source=source) from None
        raise AlconError(f"the planner module does not import: {type(err).__name__}: {err}", source=source) from None
    except (Exception, SystemExit) as err:  # a plugin's own code may raise anything while it is imported
        raise AlconError(f"the planner module does not import: {type(err).__name__}: {err}", source=source) from None
    names = _register(_checked(_defined_planners(module), source), source)
    _MODULES[source] = names
    return names


def register_modules(specs: Iterable[str]) -> None:
    """:func:`register_module` for each of ``specs`` (a run's :attr:`~alcon.eval.runner.RunConfig.plugins`)."""
    for spec in specs:
        register_module(spec)


def _from_entry_point(name: str) -> PlannerEntry | None:
    """Load the installed entry point ``name`` and register what it holds; None when none is installed."""
    eps = _installed(name)
    if not eps:
        return None
    distinct = {ep.value for ep in eps}
    if len(distinct) > 1:
        raise AlconError(f"the planner '{name}' is installed twice, as {' and '.join(sorted(distinct))} "
                         f"(entry-point group {ENTRY_POINT_GROUP}); uninstall one")
    ep = eps[0]
    source = f"entry point {name} = {ep.value}"
    try:
        obj = ep.load()
    except (Exception, SystemExit) as err:
        raise AlconError(f"the planner entry point does not load: {type(err).__name__}: {err}", source=source) from None
    if isinstance(obj, ModuleType):
        classes = _checked(_defined_planners(obj), source)
    elif isinstance(obj, type) and issubclass(obj, Planner) and not inspect.isabstract(obj):
        classes = _checked([obj], source)
    else:
        raise AlconError(f"the entry point holds a {type(obj).__name__}, not a concrete Planner subclass or a module of them",
                         source=source)
    if name not in (c.name for c in classes):
        raise AlconError(f"the entry point gives the planners {', '.join(c.name for c in classes)}, none named '{name}'", source=source)
    _register(classes, source)
    return PLANNERS[name]


def _entry(name: str) -> PlannerEntry:
    entry = PLANNERS.get(name) if isinstance(name, str) else None
    if entry is None and isinstance(name, str):
        entry = _from_entry_point(name)
    if entry is None:
        raise AlconError(f"unknown planner '{name}'; choose from {', '.join(known_names())}")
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
