"""A sealed observation (SPEC §7): what a planner is handed holds only what a robot has.

A snooping planner walks everything it is given (the observation at ``reset``, the decision, its
observation and prior at every ``choose``) through every attribute, ``__dict__`` and ``__slots__``
entry, property, container item, array base, closure cell, default, ``functools.partial`` part,
bound method's ``__self__`` and weak reference, and reports any path to the truth: an object of
the simulator's (the simulation, the scene and its ground truth, the workspace, the episode spec,
a drift, the mapped prior's true route, the camera on the true map), the true map's cells,
traversable mask, opaque cells or object ids (the object or any array equal to it), or the true
PVP (its point in metres or its cell, alone or in a list of points). Function globals are
not walked: they reach every module of the process, which a planner may import anyway; the seal
is that nothing handed to a planner refers to the truth. The walker is shown to find the truth
where it is (the unsealed partial a prior used to hold, and an oracle).
"""

from __future__ import annotations

import functools
import types
import weakref
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pytest

from alcon.eval.runner import RunConfig, episode_spec, run_episode, scene_for
from alcon.planners.base import NOTHING, Choice, Planner
from alcon.planners.geometric import NearestFrontier, Oracle
from alcon.planning.decision import Decision
from alcon.sim.detection import Detector
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, TargetSpec
from alcon.sim.mapped_prior import Traversal
from alcon.sim.observation import Observation
from alcon.sim.prior import Drift
from alcon.sim.scene import GroundTruth, Scene
from alcon.sim.simulation import Simulation
from alcon.world.workspace import Workspace

TRUTH_TYPES = (Simulation, Scene, GroundTruth, Workspace, Detector, EpisodeSpec, TargetSpec, Drift, Traversal)
"""The simulator's objects: each holds the true map or the true PVP."""

ATOMS = (type(None), bool, int, float, complex, str, bytes, np.generic, np.random.Generator, np.random.BitGenerator)


@dataclass(frozen=True)
class Truth:
    """What must not be reachable, for one episode."""

    arrays: tuple[np.ndarray, ...]
    """The true map's cells, traversable masks, opaque cells and object ids."""
    sensors: tuple[object, ...]
    """The scene's cameras on the true map."""
    pvp_xy: tuple[tuple[float, float], ...]
    pvp_cell: tuple[tuple[int, int], ...]

    @classmethod
    def of(cls, scene: Scene, spec: EpisodeSpec) -> Truth:
        arrays = (scene.grid.cells, scene.truth.grid.cells, scene.traversable, scene.truth.traversable, scene.opaque,
                  scene.object_id)
        return cls(arrays, (scene.sensor, scene.truth.sensor), tuple(t.pvp_xy for t in spec.targets),
                   tuple(t.pvp_cell for t in spec.targets))

    def why(self, obj: object) -> str | None:
        """What truth ``obj`` is, or None."""
        if isinstance(obj, TRUTH_TYPES):
            return type(obj).__name__
        if any(obj is s for s in self.sensors):
            return "the camera on the true map"
        if isinstance(obj, np.ndarray):
            for a in self.arrays:
                if obj is a or (obj.shape == a.shape and np.array_equal(obj, a)):
                    return "the true map"
            if obj.ndim in (1, 2) and obj.shape[-1] == 2 and obj.dtype.kind in "iuf":  # a point, or a list of points
                for p in obj.reshape(-1, 2).tolist():
                    why = self._point(tuple(p))
                    if why is not None:
                        return why
            return None
        if isinstance(obj, (tuple, list)) and len(obj) == 2 and all(isinstance(v, (int, float, np.number)) for v in obj):
            return self._point(tuple(obj))
        return None

    def _point(self, p: tuple[float, ...]) -> str | None:
        if any(np.allclose(p, q, rtol=0, atol=1e-9) for q in self.pvp_xy):
            return "the true PVP (m)"
        if all(float(v).is_integer() for v in p) and tuple(int(v) for v in p) in self.pvp_cell:
            return "the true PVP cell"
        return None


def _children(obj: object) -> Iterator[tuple[str, object]]:
    """Everything ``obj`` refers to that a planner could reach from it, by name."""
    if isinstance(obj, np.ndarray):
        if obj.base is not None:
            yield ".base", obj.base
        return
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield f"[key {k!r}]", k
            yield f"[{k!r}]", v
        return
    if isinstance(obj, (list, tuple, set, frozenset, deque)):
        for i, v in enumerate(obj):
            yield f"[{i}]", v
        return
    if isinstance(obj, functools.partial):
        yield ".func", obj.func
        yield ".args", obj.args
        yield ".keywords", obj.keywords
        return
    if isinstance(obj, weakref.ref):
        yield "()", obj()
        return
    if isinstance(obj, types.MethodType):
        yield ".__self__", obj.__self__
        yield ".__func__", obj.__func__
        return
    if isinstance(obj, types.FunctionType):
        for i, cell in enumerate(obj.__closure__ or ()):
            yield f".__closure__[{i}]", cell.cell_contents
        yield ".__defaults__", obj.__defaults__
        yield ".__kwdefaults__", obj.__kwdefaults__
        if hasattr(obj, "__wrapped__"):
            yield ".__wrapped__", obj.__wrapped__
        return
    if isinstance(obj, (types.BuiltinFunctionType, types.ModuleType, type)):
        return  # a module or class reaches every global of the process; a builtin holds nothing of ours
    if hasattr(obj, "__dict__"):
        yield ".__dict__", vars(obj)
    for klass in type(obj).__mro__:
        for slot in getattr(klass, "__slots__", ()):
            if hasattr(obj, slot):
                yield f".{slot}", getattr(obj, slot)
    members = {name: member for klass in reversed(type(obj).__mro__) for name, member in vars(klass).items()}
    for name, member in members.items():
        if isinstance(member, (property, functools.cached_property)) or (hasattr(member, "__get__") and not callable(member)):
            try:
                value = getattr(obj, name)
            except Exception:  # a property that needs state the object lacks reaches nothing
                continue
            yield f".{name}", value
        elif callable(member) and not name.startswith("__"):
            try:
                yield f".{name}", getattr(obj, name)  # the bound method: its __self__ and closure
            except Exception:
                continue


def snoop(roots: dict[str, object], truth: Truth) -> list[str]:
    """Paths from ``roots`` to the truth."""
    found: list[str] = []
    seen: set[int] = set()
    keep: list[object] = []  # keep walked objects alive, so that ids are not reused
    queue: deque[tuple[str, object]] = deque(roots.items())
    while queue:
        path, obj = queue.popleft()
        if id(obj) in seen:
            continue
        seen.add(id(obj))
        keep.append(obj)
        why = truth.why(obj)
        if why is not None:
            found.append(f"{path}: {why}")
            continue
        if isinstance(obj, ATOMS):
            continue
        for name, child in _children(obj):
            queue.append((path + name, child))
    return found


class Snoop(Planner):
    """Reaches for the truth in everything it is handed, then plans as ``nf``."""

    name = "snoop"

    def __init__(self, truth: Truth):
        self._truth = truth
        self._nf = NearestFrontier()
        self.found: list[str] = []
        self.walks = 0

    def reset(self, obs: Observation, rng: np.random.Generator) -> None:
        super().reset(obs, rng)
        self._nf.reset(obs, rng)
        self.found += snoop({"obs": obs, "rng": rng}, self._truth)
        self.walks += 1

    def choose(self, decision: Decision) -> Choice:
        self.found += snoop({"decision": decision, "obs": decision.obs, "prior": decision.obs.prior}, self._truth)
        self.walks += 1
        grid = decision.obs.prior.grid  # read: a made prior is walked too
        self.found += snoop({"prior grid": grid, "prior": decision.obs.prior}, self._truth)
        return self._nf.choose(decision) if decision.frontiers else NOTHING


def config(prior: str) -> RunConfig:
    return RunConfig(("procedural:0",), 0, EpisodeConfig(rf_decisions=0, max_decisions=4, prior_model=prior))  # type: ignore[arg-type]


@pytest.mark.parametrize("prior", ["rigid", "mapped"])
def test_a_planner_reaches_neither_the_true_map_nor_the_true_pvp(prior: str) -> None:
    run = config(prior)
    walks = 0
    for episode in range(2):
        spec = episode_spec(run, episode)
        assert spec is not None and spec.prior_model == prior
        scene = scene_for(spec.workspace, run.furnish_seed, run.robot)
        planner = Snoop(Truth.of(scene, spec))
        row = run_episode(run, spec, planner)
        assert planner.found == [], planner.found[:5]
        walks += planner.walks
        assert row.planner == "snoop" and row.decisions >= 1
    assert walks >= 4  # a reset and at least one decision per episode were walked


def test_the_walker_finds_the_truth_where_it_is() -> None:
    run = config("rigid")
    spec = episode_spec(run, 0)
    assert spec is not None
    scene = scene_for(spec.workspace, run.furnish_seed, run.robot)
    truth = Truth.of(scene, spec)
    t0 = spec.targets[0]
    drift = Drift(t0.pvp_xy, (t0.pred_xy[0] - t0.pvp_xy[0], t0.pred_xy[1] - t0.pvp_xy[1]), t0.rotation_rad)
    # What a prior held before it was sealed: a partial over the true grid.
    unsealed = types.SimpleNamespace(source=functools.partial(drift.moved_grid, scene.grid))
    assert any(p.startswith("prior.__dict__['source'].func.__self__") for p in snoop({"prior": unsealed}, truth))
    assert any("the true map" in p for p in snoop({"prior": unsealed}, truth))
    # A closure over a copy of the true cells, and the true PVP in an oracle's arrays.
    copy = scene.grid.cells.copy()
    assert snoop({"f": lambda: copy}, truth) == ["f.__closure__[0]: the true map"]
    assert "oracle.__dict__['_pvps']: the true PVP cell" in snoop({"oracle": Oracle(spec)}, truth)


@pytest.mark.parametrize("name", ["oracle", "oracle-map"])
def test_the_oracles_are_still_told_the_truth_and_reach_the_target(name: str) -> None:
    run = RunConfig(("procedural:0",), 0)  # the paper protocol
    for episode in range(2):
        spec = episode_spec(run, episode)
        assert spec is not None
        row = run_episode(run, spec, name)
        assert row.planner == name and row.success == 1
