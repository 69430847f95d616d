"""An episode in the changed world: the world the robot runs in is not the prior's (SPEC §4.2).

:func:`changed_episode` runs after an episode is sampled on the prior's world (rigid, mapped or
log): the start, the targets and the prior stay, and :func:`~alcon.world.change.change_world`,
drawn from the episode's own stream (``[seed, episode, CHANGE_STREAM]``, so no other draw moves),
changes the true map with the start's disc of :data:`START_CLEAR_M` kept clear, the targets held
in place and the candidates' success regions as the goals it keeps one of reachable. The changed
scene's traversable area is the start's connected component (the doors may cut it off the largest
one), and ℓ is read there, to the nearest success region it still reaches.

ℓ is never shorter than on the prior's world [ours]: closed doors and seals only add obstacles,
so they cannot shorten it, but a moved or removed object can open a shorter way or a new view of
a target. Where it does, every object change is undone and the doors and seals are kept; where the
seals then leave no candidate reachable (a moved object had opened the way round them), the episode
runs in the prior's world (an empty record). The prior itself always shows the prior's world
(:meth:`~alcon.sim.episodes.EpisodeSpec.prior` on the scene the spec was sampled on).

The changed scene is rebuilt from the spec alone (the change is a function of the episode's
stream), and kept in :data:`CHANGED_SCENES`; a workspace's doors and regions (about a second on a
building floor) in :data:`_DOORS`.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from alcon.sim.episodes import CHANGE_STREAM, EpisodeConfig, EpisodeSpec
from alcon.sim.scene import ByteLru, Scene
from alcon.world.change import ChangeConfig, ChangeRecord, Door, change_world, find_doors, workspace_regions
from alcon.world.grid import OCCUPIED, Grid
from alcon.world.workspace import Workspace

START_CLEAR_M: float = 0.5
"""Radius of the disc around the start that no moved object or closed door covers [ours]."""

CHANGED_SCENE_CACHE_BYTES: int = 128 * 2**20
"""Bytes of changed scenes a process keeps (:attr:`Scene.nbytes`): a benchmark job needs its
episode's, once to sample the episode and once per planner run."""

DOOR_CACHE_BYTES: int = 64 * 2**20
"""Bytes of workspaces' regions and doors a process keeps."""

_SceneKey = tuple[int, str, int, int, tuple[int, int], tuple[int, ...], ChangeConfig, float]
CHANGED_SCENES: ByteLru[_SceneKey, tuple[weakref.ref[Scene], Scene, ChangeRecord]] = ByteLru(
    CHANGED_SCENE_CACHE_BYTES, lambda entry: entry[1].nbytes
)
"""Changed scenes by (prior scene, workspace, seed, episode, start, targets, change, goal reach);
each entry holds a weak reference to its prior scene, so a recycled id is never mistaken for it."""

_DOORS: ByteLru[tuple[int, ChangeConfig], tuple[weakref.ref[Workspace], NDArray[np.int32], tuple[Door, ...]]] = ByteLru(
    DOOR_CACHE_BYTES, lambda entry: int(entry[1].nbytes) + sum(int(d.cells.nbytes) for d in entry[2])
)


def doors_of(workspace: Workspace, config: ChangeConfig) -> tuple[NDArray[np.int32], tuple[Door, ...]]:
    """The regions and doors of ``workspace`` (:func:`~alcon.world.change.find_doors`), cached per
    workspace object; they do not depend on the rate."""
    key = (id(workspace), replace(config, rate=0.0))
    entry = _DOORS.get(key)
    if entry is None or entry[0]() is not workspace:
        regions = workspace_regions(workspace, config)
        entry = (weakref.ref(workspace), regions, find_doors(workspace, config, regions))
        _DOORS.put(key, entry)
    return entry[1], entry[2]


def shortest_m(scene: Scene, spec: EpisodeSpec, limit_m: float) -> float:
    """ℓ on ``scene``: the geodesic distance from the true cell holding the start to the nearest
    success region of the spec's targets (inf when none is reached within ``limit_m``)."""
    return float(scene.goal_field(spec.object_ids, limit_m).at(scene.truth_cell(spec.start_cell)))


def _start_disc(grid: Grid, start_xy: tuple[float, float]) -> NDArray[np.bool_]:
    """The cells of ``grid`` whose centres lie within :data:`START_CLEAR_M` of the start."""
    rows, cols = grid.shape
    centres = grid.cell_to_world(np.moveaxis(np.indices((rows, cols)), 0, -1))
    disc: NDArray[np.bool_] = np.hypot(centres[..., 0] - start_xy[0], centres[..., 1] - start_xy[1]) <= START_CLEAR_M
    return disc


def build_changed_scene(scene: Scene, spec: EpisodeSpec, config: EpisodeConfig) -> tuple[Scene, ChangeRecord]:
    """The changed scene of ``spec`` and its record (module docstring), made anew: :func:`changed_scene`
    without its cache (``oracle-map`` keeps only the changed map and graph)."""
    truth = scene.truth
    ws = truth.workspace
    regions, doors = doors_of(ws, config.change)
    start = scene.truth_cell(spec.start_cell)
    new_ws, record = change_world(
        ws, config.change, np.random.default_rng([spec.seed, spec.episode, CHANGE_STREAM]),
        start_cell=(int(start[0]), int(start[1])), goals=[scene.success_region(i) for i in spec.object_ids],
        keep_clear=_start_disc(ws.grid, spec.start_xy), fixed_objects=spec.object_ids, doors=doors, regions=regions,
    )
    if new_ws is ws:
        return scene, record

    def make(world: Workspace) -> Scene:
        return Scene(world, scene.robot, scene.grid.resolution_m, anchor_xy=spec.start_xy)

    new = make(new_ws)
    before_m = shortest_m(scene, spec, config.goal_reach_m)
    if record.objects and shortest_m(new, spec, config.goal_reach_m) < before_m - 1e-9:
        # An object change opened a shorter way: undo them all, keep the doors and seals.
        cells = ws.grid.cells.copy()
        for shut in (record.closed_cells, record.sealed_cells):
            cells[shut[:, 0], shut[:, 1]] = OCCUPIED
        new_ws = replace(new_ws, grid=Grid(cells, ws.grid.frame), objects=ws.objects)
        record = replace(record, objects=())
        new = make(new_ws)
    if not math.isfinite(shortest_m(new, spec, config.goal_reach_m)):
        return scene, ChangeRecord()
    return new, record


def changed_scene(scene: Scene, spec: EpisodeSpec, config: EpisodeConfig) -> tuple[Scene, ChangeRecord]:
    """The scene of the world ``spec`` runs in and what changed, for an episode sampled on ``scene``
    (the prior's world) under ``config`` (its change rate above 0); from :data:`CHANGED_SCENES`.
    The same for the spec before and after :func:`changed_episode` (only ℓ and the record differ)."""
    key = (id(scene), spec.workspace, spec.seed, spec.episode, spec.start_cell, tuple(spec.object_ids), config.change,
           config.goal_reach_m)
    entry = CHANGED_SCENES.get(key)
    if entry is None or entry[0]() is not scene:
        new, record = build_changed_scene(scene, spec, config)
        entry = (weakref.ref(scene), new, record)
        CHANGED_SCENES.put(key, entry)
    return entry[1], entry[2]


def changed_episode(scene: Scene, spec: EpisodeSpec, config: EpisodeConfig) -> EpisodeSpec:
    """``spec``, sampled on ``scene``, in the changed world: its record and ℓ there (never shorter
    than ``spec``'s; module docstring)."""
    new, record = changed_scene(scene, spec, config)
    return replace(spec, shortest_m=shortest_m(new, spec, config.goal_reach_m), change=record)


def oracle_goal_cells(scene: Scene, spec: EpisodeSpec, limit_m: float = math.inf) -> NDArray[np.int64]:
    """Per target of ``spec``, the planning cell an oracle is told to drive to in ``scene``, the
    world the episode runs in: the PVP while it lies in the target's success region there; where a
    changed world hides the landmark from it (a moved object in the view, SPEC §4.2), the region's
    cell that a shortest way from the PVP reaches first, or the nearest one where none leaves it.
    A target no cell of ``scene`` sees keeps its PVP."""
    out = np.array([t.pvp_cell for t in spec.targets], dtype=np.int64).reshape(-1, 2)
    truth = scene.truth.grid.frame
    for i, t in enumerate(spec.targets):
        region = scene.success_region(t.object_id)
        at = truth.world_to_cell(np.asarray(t.pvp_xy, dtype=np.float64))
        if len(region) == 0 or (region == at).all(axis=1).any():
            continue
        field = scene.goal_field([t.object_id], limit_m)
        path = field.path_from_source(at) if bool(truth.contains(at)) else np.zeros((0, 2), np.int64)
        cell = path[0] if len(path) else region[int(np.argmin(((region - at) ** 2).sum(axis=1)))]
        out[i] = scene.grid.world_to_cell(truth.cell_to_world(cell))
    return out
