"""Per-workspace geometry, computed once and shared by every episode on it (SPEC §2, §5, §14).

A scene has two grids. The robot lives on the *planning grid*: the workspace resampled to
``planning_resolution_m`` (0.1 m, the paper's cells; :mod:`alcon.world.resample`), where the
simulator senses, maps, detects and drives, exactly as a robot stack would hand its map to the
planner. Ground truth lives on the *true map* at its own resolution (:class:`GroundTruth`): the
success regions, the geodesic distance to them (l and the distance to goal) and recognition of
the target. For a map already at the planning resolution the two are one and the same objects.

A scene is lean: its success regions and goal fields are computed per target when first asked
for, the goal fields are kept in a cache bounded by bytes (:data:`GOAL_FIELD_CACHE_BYTES`), and
:meth:`Scene.memory` says what it holds, by part, for the byte-bounded caches of scenes
(:data:`alcon.eval.runner.SCENE_CACHE_BYTES`) and of true graphs (``oracle-map``). Goal fields
stay float64: they give l and the distance to goal of every row (SPEC §5, §13), which float32
would change.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterator
from dataclasses import replace
from typing import Any, Generic, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from alcon.sim.robot import RobotModel
from alcon.sim.sensing import Sensor
from alcon.world.geodesic import GeodesicField, GridGraph
from alcon.world.grid import FREE, Grid
from alcon.world.resample import PLANNING_RESOLUTION_M, resample_grid, sample_nearest, source_ranges
from alcon.world.traversability import EIGHT_CONNECTED, main_component, traversable_mask
from alcon.world.workspace import Workspace

GOAL_FIELD_CACHE_BYTES: int = 8 * 2**20
"""Bytes of goal fields a scene keeps, the newest kept even when it alone is larger (a field is 9
bytes a cell: a float64 distance and an int8 step; 21 MB on the largest KTH floor, 2.4 M cells).

A benchmark job needs one field, its episode's: when it draws the episode and again for each
planner's distance to goal. Another episode rarely has the same targets, so older fields are
kept only while they are small (dozens of an apartment's), not at the cost of whole scenes."""



K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class ByteLru(Generic[K, V]):
    """A least-recently-used cache bounded by bytes, not by count (issue 16).

    A value may grow after it is stored (a scene fills its goal fields as episodes use it), so
    ``size(value)`` is read again for the entry touched by :meth:`get` or :meth:`put` and for the
    one touched before it (the one in use since), and for all in :attr:`nbytes`. Each touch then
    drops the least recently used entries until the total fits ``budget_bytes``, but never the
    newest: a value larger than the budget is kept, alone. Not thread-safe, like the scenes it holds.
    """

    def __init__(self, budget_bytes: int, size: Callable[[V], int]):
        self.budget_bytes = int(budget_bytes)
        self._size = size
        self._items: OrderedDict[K, V] = OrderedDict()
        self._bytes: dict[K, int] = {}
        self._total = 0

    def get(self, key: K) -> V | None:
        """The value of ``key``, now the most recently used, or None."""
        if key not in self._items:
            return None
        self._touch(key, self._newest())
        return self._items[key]

    def put(self, key: K, value: V) -> None:
        """Store ``value`` as the most recently used, then trim to the budget."""
        before = self._newest()
        self._items[key] = value
        self._touch(key, before)

    def get_or_make(self, key: K, make: Callable[[], V]) -> V:
        """The value of ``key``, made by ``make()`` and stored on a miss."""
        value = self.get(key)
        if value is None:
            value = make()
            self.put(key, value)
        return value

    @property
    def nbytes(self) -> int:
        """What the entries hold now (every size read again)."""
        for key in self._items:
            self._measure(key)
        return self._total

    def clear(self) -> None:
        self._items.clear()
        self._bytes.clear()
        self._total = 0

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: object) -> bool:
        return key in self._items

    def __iter__(self) -> Iterator[K]:
        """Keys, least recently used first."""
        return iter(list(self._items))

    def _measure(self, key: K) -> None:
        size = int(self._size(self._items[key]))
        self._total += size - self._bytes.get(key, 0)
        self._bytes[key] = size

    def _newest(self) -> K | None:
        return next(reversed(self._items), None)

    def _touch(self, key: K, before: K | None) -> None:
        if before is not None and before != key:
            self._measure(before)  # in use since it was touched: it may have grown
        self._items.move_to_end(key)
        self._measure(key)
        while self._total > self.budget_bytes and len(self._items) > 1:
            old, _ = self._items.popitem(last=False)
            self._total -= self._bytes.pop(old)


def array_bytes(obj: object) -> int:
    """Bytes of the numpy arrays among ``obj``'s attributes (e.g. a :class:`GeodesicField`'s)."""
    return sum(v.nbytes for v in vars(obj).values() if isinstance(v, np.ndarray))


def _component(mask: NDArray[np.bool_], grid: Grid, anchor_xy: tuple[float, float] | None) -> NDArray[np.bool_]:
    """The largest 8-connected component of ``mask``, or with ``anchor_xy`` the one holding its cell
    (none when that cell is not in ``mask``): a changed world's closed doors may cut the start off
    the largest one (SPEC §4.2)."""
    if anchor_xy is None:
        return main_component(mask)
    cell = grid.world_to_cell(np.asarray(anchor_xy, dtype=np.float64))
    r, c = int(cell[0]), int(cell[1])
    if not (0 <= r < mask.shape[0] and 0 <= c < mask.shape[1]) or not mask[r, c]:
        return np.zeros_like(mask, dtype=bool)
    labels, _ = ndimage.label(mask, structure=EIGHT_CONNECTED)
    own: NDArray[np.bool_] = labels == labels[r, c]
    return own


def _narrow_ids(ids: NDArray[np.int32]) -> NDArray[np.signedinteger[Any]]:
    """Per-cell object ids (-1 for none) as int16 when they fit: half the bytes, the same values."""
    return ids.astype(np.int16) if int(ids.max(initial=-1)) <= np.iinfo(np.int16).max else ids


class MemoryParts:
    """Bytes by part, each array counted once however many parts share it (or views of it)."""

    def __init__(self) -> None:
        self.parts: dict[str, int] = {}
        self._seen: set[int] = set()

    def add(self, part: str, *arrays: NDArray[Any] | None, extra: int = 0) -> None:
        total = extra
        for a in arrays:
            if a is None:
                continue
            owner = a.base if isinstance(a.base, np.ndarray) else a
            if id(owner) not in self._seen:
                self._seen.add(id(owner))
                total += owner.nbytes
        self.parts[part] = self.parts.get(part, 0) + total

    def add_grid(self, prefix: str, ws: Workspace, traversable: NDArray[np.bool_], sensor: Sensor,
                 object_id: NDArray[Any], graph: GridGraph | None) -> None:
        """One grid's parts: the workspace's cells and room ids, the mask, the sensor's own bytes
        (:attr:`Sensor.nbytes <alcon.sim.sensing.Sensor.nbytes>`), the object ids, and what a built
        graph holds beyond the mask."""
        self.add(prefix + "workspace", ws.grid.cells, ws.room_ids)
        self.add(prefix + "traversable", traversable)
        self.add(prefix + "sensor", extra=sensor.nbytes)
        self.add(prefix + "object_id", object_id)
        if graph is not None:
            self.add(prefix + "graph", *(v for v in vars(graph).values() if isinstance(v, np.ndarray)))


class GroundTruth:
    """A workspace at its own resolution: traversable area, sensor, success regions and goal fields."""

    def __init__(self, workspace: Workspace, robot: RobotModel = RobotModel(), anchor_xy: tuple[float, float] | None = None):
        self.workspace = workspace
        self.grid = workspace.grid
        self.robot = robot
        self.traversable: NDArray[np.bool_] = _component(traversable_mask(workspace.grid, robot.radius_m), workspace.grid, anchor_xy)
        """Robot-centre cells of the main 8-connected component (SPEC §2), or of the one holding
        ``anchor_xy`` (a changed world's start: SPEC §4.2)."""
        self.sensor: Sensor = robot.fov.on_grid(self.opaque, workspace.grid.frame)
        """The robot's camera on the true map (the robot model's sensor model)."""
        self.object_id: NDArray[np.signedinteger[Any]] = _narrow_ids(workspace.object_id_map())
        """Per-cell object id, -1 for none (int16 while the ids fit)."""
        self._regions: dict[int, NDArray[np.int64]] = {}
        self._goal_fields: ByteLru[tuple[tuple[int, ...], float], GeodesicField] = ByteLru(GOAL_FIELD_CACHE_BYTES, array_bytes)
        self._object_cells: dict[int, NDArray[np.int64]] = {}
        self._graph: GridGraph | None = None

    @property
    def opaque(self) -> NDArray[np.bool_]:
        """Cells that block sight: made when asked for, not held (the sensor holds its own copy)."""
        opaque: NDArray[np.bool_] = self.grid.cells != FREE
        return opaque

    @property
    def graph(self) -> GridGraph:
        """The traversable cells' graph, built when first asked for."""
        if self._graph is None:
            self._graph = GridGraph.build(self.traversable, self.grid.resolution_m)
        return self._graph

    def graph_if_built(self) -> GridGraph | None:
        """:attr:`graph` if it has been asked for, else None (building nothing)."""
        return self._graph

    def memory(self, parts: MemoryParts | None = None, prefix: str = "") -> dict[str, int]:
        """Bytes held, by part: the workspace's grid and room ids (shared with
        :func:`~alcon.world.catalog.open_workspace`'s cache), the traversable mask, the sensor, the
        object ids, object cells, success regions, goal fields, and what the graph holds beyond the
        mask. Counted into ``parts`` when given (its arrays count once), each name after ``prefix``."""
        parts = MemoryParts() if parts is None else parts
        parts.add_grid(prefix, self.workspace, self.traversable, self.sensor, self.object_id, self.graph_if_built())
        parts.add(prefix + "object_cells", *self._object_cells.values())
        parts.add(prefix + "success_regions", *self._regions.values())
        parts.add(prefix + "goal_fields", extra=self._goal_fields.nbytes)
        return parts.parts

    def object_cells(self, object_id: int) -> NDArray[np.int64]:
        """``(n, 2)`` cells the object owns in :attr:`object_id` (cached)."""
        if object_id not in self._object_cells:
            self._object_cells[object_id] = np.argwhere(self.object_id == object_id)
        return self._object_cells[object_id]

    def success_region(self, object_id: int) -> NDArray[np.int64]:
        """``(n, 2)`` traversable cells within the recognition radius of the object box that see one of its cells.

        Line of sight uses the sensor's own rays, so a robot standing in the region and facing
        the object recognises it (SPEC §5). Only the object's rim cells, those with a free
        4-neighbour, need testing: a ray enters a cell from a 4-neighbour or slips in between two,
        so it reaches no other cell (inner cells, and faces against a wall or another object).
        Each candidate is tried against its nearest rim cell first, and only the few that do not
        see it against the others.
        """
        if object_id in self._regions:
            return self._regions[object_id]
        obj = self.workspace.objects[object_id]
        radius_m = self.robot.recognition_radius_m
        frame = self.grid.frame
        rows, cols = self.grid.shape
        x0, y0, x1, y1 = obj.bounds_xy
        (r0, c0), (r1, c1) = frame.world_to_cell([[x0 - radius_m, y0 - radius_m], [x1 + radius_m, y1 + radius_m]])
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, rows - 1), min(c1, cols - 1)
        rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
        cand = np.stack([rr.ravel(), cc.ravel()], axis=-1)
        cand = cand[self.traversable[cand[:, 0], cand[:, 1]]]
        cand = cand[obj.distance_m(frame.cell_to_world(cand)) <= radius_m]
        own = self.object_id == object_id
        cells = np.argwhere(own[max(r0 - 1, 0) : r1 + 2, max(c0 - 1, 0) : c1 + 2]) + (max(r0 - 1, 0), max(c0 - 1, 0))
        padded = np.pad(self.opaque, 1, constant_values=True)
        enclosed = (
            padded[cells[:, 0], cells[:, 1] + 1] & padded[cells[:, 0] + 2, cells[:, 1] + 1]
            & padded[cells[:, 0] + 1, cells[:, 1]] & padded[cells[:, 0] + 1, cells[:, 1] + 2]
        )
        rim = cells[~enclosed]
        if len(cand) and len(rim):
            seen = self._sees_rim(cand, rim)
            cand = cand[seen]
        else:
            cand = cand[:0]
        region: NDArray[np.int64] = cand
        self._regions[object_id] = region
        return region

    def _sees_rim(self, cand: NDArray[np.int64], rim: NDArray[np.int64], chunk: int = 1 << 18) -> NDArray[np.bool_]:
        """Whether each candidate cell has line of sight to any rim cell."""
        _, nearest = cKDTree(rim).query(cand)
        seen = self.sensor.line_of_sight(cand, rim[np.asarray(nearest, dtype=np.int64)])
        todo = np.flatnonzero(~seen)
        per = max(1, chunk // max(len(rim), 1))
        for i in range(0, len(todo), per):
            part = todo[i : i + per]
            pairs = self.sensor.line_of_sight(np.repeat(cand[part], len(rim), axis=0), np.tile(rim, (len(part), 1)))
            seen[part] = pairs.reshape(len(part), len(rim)).any(axis=1)
        return seen

    def goal_field(self, object_ids: list[int], limit_m: float = math.inf) -> GeodesicField:
        """Geodesic distance to the nearest success region of any of ``object_ids`` (cached), up to
        ``limit_m`` (an episode's :attr:`~alcon.sim.episodes.EpisodeConfig.goal_reach_m`: farther
        cells are inf).

        The same field gives the start's l when an episode is sampled and every planner's final
        distance to goal; on a building floor it is the costliest single computation.
        """
        ids = tuple(sorted(object_ids))

        def make() -> GeodesicField:
            regions = [self.success_region(i) for i in ids]
            sources = np.concatenate(regions) if regions else np.zeros((0, 2), np.int64)
            return self.graph.field(sources, limit_m=limit_m)

        return self._goal_fields.get_or_make((ids, limit_m), make)

    def recognises(self, world_xy: ArrayLike, yaw_rad: float, object_ids: NDArray[np.int64]) -> bool:
        """Whether a robot at ``world_xy`` facing ``yaw_rad`` sees a cell of any of ``object_ids``
        within the recognition radius of its box (SPEC §3), on this map."""
        xy = np.asarray(world_xy, dtype=np.float64)
        near = [int(i) for i in object_ids if self.workspace.objects[int(i)].distance_m(xy) <= self.robot.recognition_radius_m]
        if not near:
            return False
        cell = self.grid.world_to_cell(xy)
        cells = np.concatenate([self.object_cells(i) for i in near])
        return self.sensor.sees_any((int(cell[0]), int(cell[1])), yaw_rad, cells)


def planning_workspace(workspace: Workspace, resolution_m: float = PLANNING_RESOLUTION_M) -> Workspace:
    """``workspace`` on its planning grid: the conservatively resampled grid, room ids by nearest
    cell, the same objects and rooms (world boxes). The workspace itself when nothing changes."""
    grid = resample_grid(workspace.grid, resolution_m)
    if grid is workspace.grid:
        return workspace
    rooms = None if workspace.room_ids is None else sample_nearest(workspace.room_ids, workspace.grid.frame, grid.frame)
    return replace(workspace, grid=grid, room_ids=rooms)


class Scene:
    """A workspace on the planning grid plus its traversable area, graph and sensor, and its ground
    truth (:class:`GroundTruth`), all for one robot."""

    def __init__(
        self, workspace: Workspace, robot: RobotModel = RobotModel(), planning_resolution_m: float = PLANNING_RESOLUTION_M,
        anchor_xy: tuple[float, float] | None = None,
    ):
        self.truth = GroundTruth(workspace, robot, anchor_xy)
        """The true map at its own resolution: success, l and the distance to goal are judged here."""
        self.workspace = planning_workspace(workspace, planning_resolution_m)
        """The workspace on the planning grid, where the robot senses and moves."""
        self.grid: Grid = self.workspace.grid
        self.robot = robot
        """The robot every episode on this scene runs (its simulation detects and recognises with it)."""
        self.same_grid = self.workspace is workspace
        """Whether the planning grid is the true map itself (then every array below is the truth's)."""
        if self.same_grid:
            self.traversable: NDArray[np.bool_] = self.truth.traversable
            self.sensor: Sensor = self.truth.sensor
            self.object_id: NDArray[np.signedinteger[Any]] = self.truth.object_id
        else:
            self.traversable = _component(traversable_mask(self.grid, robot.radius_m), self.grid, anchor_xy)
            self.sensor = robot.fov.on_grid(self.opaque, self.grid.frame)
            self.object_id = _narrow_ids(self.workspace.object_id_map())
        """Robot-centre cells of the main 8-connected component of the planning grid (SPEC §2; with
        ``anchor_xy``, of the one holding it), the
        robot's camera on it and the per-cell object id (-1 for none; int16 while the ids fit)."""
        self._graph: GridGraph | None = None

    @property
    def opaque(self) -> NDArray[np.bool_]:
        """The planning grid's cells that block sight: made when asked for, not held."""
        return self.truth.opaque if self.same_grid else self.grid.cells != FREE

    @property
    def graph(self) -> GridGraph:
        """The planning grid's traversable graph (the truth's on the same grid), built when first asked for."""
        if self.same_grid:
            return self.truth.graph
        if self._graph is None:
            self._graph = GridGraph.build(self.traversable, self.grid.resolution_m)
        return self._graph

    def graph_if_built(self) -> GridGraph | None:
        """:attr:`graph` if it has been asked for, else None (building nothing)."""
        return self.truth.graph_if_built() if self.same_grid else self._graph

    def memory(self) -> dict[str, int]:
        """Bytes held, by part (:meth:`GroundTruth.memory`); on another grid than the true map's,
        the planning grid's parts and the truth's, prefixed ``truth.``. Shared arrays count once."""
        if self.same_grid:
            return self.truth.memory()
        parts = MemoryParts()
        parts.add_grid("", self.workspace, self.traversable, self.sensor, self.object_id, self.graph_if_built())
        return self.truth.memory(parts, "truth.")

    @property
    def nbytes(self) -> int:
        """Bytes held in all (:meth:`memory`): what a scene costs in a cache."""
        return sum(self.memory().values())

    def success_region(self, object_id: int) -> NDArray[np.int64]:
        """The object's success region, in cells of the true map (:meth:`GroundTruth.success_region`)."""
        return self.truth.success_region(object_id)

    def goal_field(self, object_ids: list[int], limit_m: float = math.inf) -> GeodesicField:
        """The ground-truth goal field, on the true map (:meth:`GroundTruth.goal_field`)."""
        return self.truth.goal_field(object_ids, limit_m)

    def truth_cell(self, cells: ArrayLike) -> NDArray[np.int64]:
        """The true map's cell holding the centre of each planning cell (``(..., 2)``)."""
        rc = np.asarray(cells, dtype=np.int64)
        if self.same_grid:
            return rc
        return self.truth.grid.world_to_cell(self.grid.cell_to_world(rc))

    def goal_distance_m(self, object_ids: list[int], limit_m: float = math.inf) -> NDArray[np.float64]:
        """Per planning cell, the least ground-truth distance to goal over the true cells it overlaps
        (at the same resolution, the goal field itself), up to ``limit_m``."""
        field = self.goal_field(object_ids, limit_m).distance_m
        if self.same_grid:
            return field
        truth = self.truth.grid.frame
        (r_lo, r_hi), (c_lo, c_hi) = source_ranges(self.grid.frame, truth, 0), source_ranges(self.grid.frame, truth, 1)
        out = np.full(self.grid.shape, np.inf)
        span_r, span_c = int((r_hi - r_lo).max(initial=0)), int((c_hi - c_lo).max(initial=0))
        ok_r, ok_c = r_hi > r_lo, c_hi > c_lo
        for a in range(span_r):
            rows = np.minimum(r_lo + a, r_hi - 1)[ok_r]
            for b in range(span_c):
                cols = np.minimum(c_lo + b, c_hi - 1)[ok_c]
                block = out[np.ix_(ok_r, ok_c)]
                out[np.ix_(ok_r, ok_c)] = np.minimum(block, field[np.ix_(rows, cols)])
        return out
