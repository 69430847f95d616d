"""The earlier traversal on a plain workspace: the route the prior map was built along (SPEC §4.1).

The route covers ``before_m`` of travel before the PVP, stands at the PVP facing the target,
then travels L ~ U[``travel_min_m``, ``travel_max_m``] and ends at the episode's start cell.
Both parts are shortest paths between random traversable waypoints; the last leg goes to the
start. [ours] A waypoint is drawn uniformly among the cells within ``leg_max_m`` of the route's
current end (geodesically), so each leg's Dijkstra runs on a small window of the map; the one
field from the start reaches only as far as the route still can (``OCTILE_PER_TAUT``·L).

Grid paths zig-zag between axis and diagonal steps, which a robot does not; each leg is pulled
taut along lines of sight through traversable cells (a segment is clear when every cell it
passes through, and the four cells at each grid line it crosses, are traversable), and the
route's length is that of the taut polyline. Poses are its vertices plus equal subdivisions of
every straight piece, at most ``step_m`` apart, so the sum of the pose-to-pose distances is the
route's length; every heading is along the motion (toward the next pose), but at the PVP, which
faces the target.

L is met to within one step: legs are added while the route can still reach the start within
L; on the leg that cannot, the route leaves it at the cell where "so far + to there + from there
to the start" comes nearest to L (it grows by at most about two cell steps from one cell to the
next). When the start is farther from the PVP than the drawn L, L is that distance.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from alcon.errors import AlconError
from alcon.world.geodesic import GridGraph
from alcon.world.grid import GridFrame

OCTILE_PER_TAUT: float = 1.0825
"""Bound on grid length per taut length: a clear segment holds an 8-connected path (Bresenham's
cells) of octile length, at most sqrt(4 - 2·sqrt(2)) = 1.0824 times the segment's."""

_EPS_CELL: float = 1e-6
"""Offset (cells) around a grid-line crossing whose four cells a clear segment must own as well:
a point on the line is assigned to one of them, and a segment through a cell corner touches all."""


@dataclass(frozen=True)
class RouteConfig:
    """The earlier traversal; defaults from SPEC §4.1."""

    before_m: float = 20.0
    """Travel covered before the PVP (m)."""
    travel_min_m: float = 30.0
    """Lower bound of the travel L ~ U[travel_min, travel_max] from the PVP to the start (m)."""
    travel_max_m: float = 150.0
    """Upper bound of L (m)."""
    step_m: float = 0.25
    """Largest distance between consecutive poses (m): habitat's forward step, the step the
    odometry model's α's are set for (:mod:`alcon.sim.odometry`)."""
    leg_max_m: float = 15.0
    """[ours] Waypoints are drawn within this geodesic distance of the route's current end (m)."""

    def __post_init__(self) -> None:
        for name in ("before_m", "travel_min_m", "travel_max_m", "step_m", "leg_max_m"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise AlconError(f"route {name.removesuffix('_m').replace('_', '-')} must be a finite length >= 0, got {value}")
        if self.step_m <= 0 or self.leg_max_m <= 0:
            raise AlconError("route step and leg-max must be > 0")
        if self.travel_min_m > self.travel_max_m:
            raise AlconError(f"route travel-min ({self.travel_min_m}) must not exceed travel-max ({self.travel_max_m})")


@dataclass(frozen=True, eq=False)
class Route:
    """The true poses of the earlier traversal."""

    world_poses: NDArray[np.float64]
    """``(n, 3)`` true poses (x m, y m, yaw rad in [-π, π)), in travel order; the last is at the start cell."""
    pvp_index: int
    """Index of the PVP's pose (at the PVP cell's centre, facing the target)."""
    travel_m: float
    """L as travelled: the length of the route from the PVP to its end (m)."""
    planned_travel_m: float
    """The L that was drawn (raised to the PVP-to-start distance when that is longer); within
    about one step of ``travel_m``."""

    @property
    def before_travel_m(self) -> float:
        """Length of the route before the PVP (m)."""
        return _length_m(self.world_poses[: self.pvp_index + 1, :2])


def _length_m(xy: NDArray[np.float64]) -> float:
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0


@njit(cache=True, nogil=True)
def _owned(mask: NDArray[np.bool_], p0: float, p1: float) -> bool:  # pragma: no cover - compiled
    """Whether the cell holding grid point ``(p0, p1)`` is on the grid and in the mask."""
    r, c = math.floor(p0), math.floor(p1)
    return 0 <= r < mask.shape[0] and 0 <= c < mask.shape[1] and bool(mask[r, c])


@njit(cache=True, nogil=True)
def _around(mask: NDArray[np.bool_], p0: float, p1: float) -> bool:  # pragma: no cover - compiled
    e = _EPS_CELL
    return (_owned(mask, p0 + e, p1 + e) and _owned(mask, p0 + e, p1 - e)
            and _owned(mask, p0 - e, p1 + e) and _owned(mask, p0 - e, p1 - e))


@njit(cache=True, nogil=True)
def _clear(mask: NDArray[np.bool_], a0: float, a1: float, b0: float, b1: float) -> bool:  # pragma: no cover - compiled
    """Whether the segment between grid points ``a`` and ``b`` is clear: the cell of each piece
    between successive grid-line crossings, and the four cells at each crossing and at both ends,
    are in the mask (an Amanatides-Woo walk)."""
    d0, d1 = b0 - a0, b1 - a1
    k0 = math.floor(a0) + 1.0 if d0 > 0 else math.ceil(a0) - 1.0
    k1 = math.floor(a1) + 1.0 if d1 > 0 else math.ceil(a1) - 1.0
    s0, s1 = (1.0 if d0 > 0 else -1.0), (1.0 if d1 > 0 else -1.0)
    t0 = (k0 - a0) / d0 if d0 != 0.0 else np.inf
    t1 = (k1 - a1) / d1 if d1 != 0.0 else np.inf
    if not _around(mask, a0, a1):
        return False
    before = 0.0
    while True:
        t = min(t0, t1, 1.0)
        middle = 0.5 * (before + t)
        if not _owned(mask, a0 + middle * d0, a1 + middle * d1) or not _around(mask, a0 + t * d0, a1 + t * d1):
            return False
        if t >= 1.0:
            return True
        if t0 == t:
            k0 += s0
            t0 = (k0 - a0) / d0
        if t1 == t:
            k1 += s1
            t1 = (k1 - a1) / d1
        before = t


@njit(cache=True, nogil=True)
def _pull(mask: NDArray[np.bool_], pts: NDArray[np.float64]) -> NDArray[np.int64]:  # pragma: no cover - compiled
    """Indices of the taut polyline's vertices among ``pts`` (see :func:`taut_polyline`)."""
    m = len(pts)
    out = np.empty(m, np.int64)
    out[0] = 0
    n, a = 1, 0
    while a < m - 1:
        ok, probe = a + 1, a + 2
        while probe < m and _clear(mask, pts[a, 0], pts[a, 1], pts[probe, 0], pts[probe, 1]):
            ok, probe = probe, a + 2 * (probe - a)
        bad = min(probe, m)
        if bad == m and ok < m - 1 and _clear(mask, pts[a, 0], pts[a, 1], pts[m - 1, 0], pts[m - 1, 1]):
            ok = m - 1
        while bad - ok > 1:
            mid = (ok + bad) // 2
            if _clear(mask, pts[a, 0], pts[a, 1], pts[mid, 0], pts[mid, 1]):
                ok = mid
            else:
                bad = mid
        out[n] = ok
        n += 1
        a = ok
    return out[:n]


def segment_clear(mask: NDArray[np.bool_], a: ArrayLike, b: ArrayLike) -> bool:
    """Whether the straight segment between grid points ``a`` and ``b`` (``(row, col)`` in cells,
    a cell's centre at its index + 0.5) passes only through cells of ``mask``, and through all four
    cells at every grid line it crosses and at its ends (so it never squeezes through a corner)."""
    p, q = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return bool(_clear(np.ascontiguousarray(mask, dtype=bool), float(p[0]), float(p[1]), float(q[0]), float(q[1])))


def taut_polyline(mask: NDArray[np.bool_], cells: ArrayLike) -> NDArray[np.float64]:
    """The taut polyline (grid points) of an 8-connected path of ``cells`` of ``mask``: from each
    vertex, the farthest path cell in sight (:func:`segment_clear`), found by doubling then
    bisecting; the next cell always counts as in sight. Its ends are the path's ends."""
    pts = np.asarray(cells, dtype=np.float64).reshape(-1, 2) + 0.5
    if len(pts) < 2:
        return pts
    out: NDArray[np.float64] = pts[_pull(np.ascontiguousarray(mask, dtype=bool), pts)]
    return out


_Home = Callable[[NDArray[np.int64]], tuple[NDArray[np.float64], float]]
"""The taut polyline from a cell to the start, and its length (m)."""


def _poly_length(pts: NDArray[np.float64], resolution_m: float) -> float:
    return _length_m(pts) * resolution_m


def _join(parts: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """Polylines end to end, each joint vertex kept once."""
    out = [parts[0]]
    for p in parts[1:]:
        out.append(p[1:] if len(out[-1]) and np.array_equal(out[-1][-1], p[0]) else p)
    return np.concatenate(out)


def _subdivide(pts: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    """The polyline's corners plus equal subdivisions of each straight piece, at most ``step`` apart
    (a vertex where the line goes straight on, such as a waypoint on it, is not a corner)."""
    if len(pts) < 2:
        return np.array(pts, dtype=np.float64)
    seg = np.diff(pts, axis=0)
    cross = seg[:-1, 0] * seg[1:, 1] - seg[:-1, 1] * seg[1:, 0]
    dot = np.einsum("ij,ij->i", seg[:-1], seg[1:])
    straight = (np.abs(cross) <= 1e-9 * np.hypot(*seg[:-1].T) * np.hypot(*seg[1:].T)) & (dot > 0)
    pts = pts[np.concatenate([[True], ~straight, [True]])]
    seg = np.diff(pts, axis=0)
    n = np.maximum(np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step - 1e-9), 1).astype(np.int64)
    which = np.repeat(np.arange(len(seg)), n)
    frac = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    return np.concatenate([pts[which] + frac[:, None] * seg[which], pts[-1:]])


class _Walker:
    """Legs between random waypoints on one traversable mask."""

    def __init__(self, graph: GridGraph, config: RouteConfig, rng: np.random.Generator):
        self.graph, self.config, self.rng = graph, config, rng
        self.res = graph.resolution_m
        self.reach = int(math.ceil(config.leg_max_m / graph.resolution_m)) + 1

    def pull(self, cells: NDArray[np.int64]) -> NDArray[np.float64]:
        return taut_polyline(self.graph.mask, cells)

    def leg(self, cell: NDArray[np.int64]) -> NDArray[np.int64]:
        """A shortest path from ``cell`` to a random waypoint within ``leg_max_m`` of it.

        Its field is computed on a window of the mask no path of that length can leave, so it is
        the field on the whole mask, cut at ``leg_max_m``."""
        rows, cols = self.graph.mask.shape
        r0, c0 = max(int(cell[0]) - self.reach, 0), max(int(cell[1]) - self.reach, 0)
        r1, c1 = min(int(cell[0]) + self.reach + 1, rows), min(int(cell[1]) + self.reach + 1, cols)
        window = GridGraph.build(self.graph.mask[r0:r1, c0:c1], self.res)
        local = np.asarray(cell) - (r0, c0)
        field = window.field(local[None, :], limit_m=self.config.leg_max_m)
        reached = np.flatnonzero(np.isfinite(field.distance_m.ravel()) & (field.distance_m.ravel() > 0.0))
        if len(reached) == 0:
            raise ValueError(f"cell {tuple(int(v) for v in cell)} has no traversable neighbour to walk to")
        pick = int(reached[self.rng.integers(len(reached))])
        path: NDArray[np.int64] = field.path_from_source(np.unravel_index(pick, field.distance_m.shape)) + (r0, c0)
        return path

    def walk(self, cell: NDArray[np.int64], length_m: float) -> NDArray[np.float64]:
        """A taut polyline (grid units) of legs from ``cell``, cut at exactly ``length_m``."""
        parts = [cell[None, :].astype(np.float64) + 0.5]
        total = 0.0
        while total < length_m:
            path = self.leg(cell)
            parts.append(self.pull(path))
            total += _poly_length(parts[-1], self.res)
            cell = path[-1]
        pts = _join(parts)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))]) * self.res
        k = int(np.searchsorted(cum, length_m, side="left"))
        if k == 0:
            return pts[:1]
        frac = (length_m - cum[k - 1]) / (cum[k] - cum[k - 1])
        return np.concatenate([pts[:k], pts[k - 1 : k] + frac * (pts[k : k + 1] - pts[k - 1 : k])])


def sample_route(
    graph: GridGraph, frame: GridFrame, pvp_cell: ArrayLike, target_xy: ArrayLike, start_cell: ArrayLike,
    config: RouteConfig, rng: np.random.Generator,
) -> Route:
    """The earlier traversal through ``graph``'s traversable cells (module docstring), in ``frame``'s world.

    ``pvp_cell`` and ``start_cell`` are traversable cells of one component; the PVP's pose faces
    ``target_xy`` (m). Draws L, then the waypoints after the PVP, then those before it, from ``rng``.
    """
    if graph.mask.shape != frame.shape:
        raise ValueError(f"graph mask {graph.mask.shape} and frame {frame.shape} differ")
    pvp, start = np.asarray(pvp_cell, dtype=np.int64), np.asarray(start_cell, dtype=np.int64)
    for name, cell in (("PVP", pvp), ("start", start)):
        if not (frame.contains(cell) and graph.mask[cell[0], cell[1]]):
            raise ValueError(f"the {name} cell {tuple(int(v) for v in cell)} is not traversable")
    res = graph.resolution_m
    planned = float(rng.uniform(config.travel_min_m, config.travel_max_m))
    walker = _Walker(graph, config, rng)
    # A cell the route may still pass lies within L of the start along a taut path, so within
    # OCTILE_PER_TAUT·L on the grid: the start's field need reach no farther.
    to_start = graph.field(start[None, :], limit_m=OCTILE_PER_TAUT * planned + 2.0 * res)
    if not np.isfinite(to_start.distance_m[pvp[0], pvp[1]]):
        to_start = graph.field(start[None, :])

    def home(cell: NDArray[np.int64]) -> tuple[NDArray[np.float64], float]:
        """The taut polyline from ``cell`` to the start and its length (m); inf beyond the field."""
        path = to_start.path_from_source(cell)
        if len(path) == 0:
            return path[:0].astype(np.float64), math.inf
        line = walker.pull(path[::-1])
        return line, _poly_length(line, res)

    direct, direct_m = home(pvp)
    if not math.isfinite(direct_m):
        raise ValueError(f"the start cell {tuple(int(v) for v in start)} cannot be reached from the PVP")
    planned = max(planned, direct_m)
    after = _after_pvp(walker, home, pvp, planned, (direct, direct_m), res)
    before = walker.walk(pvp, config.before_m)[::-1] if config.before_m > 0 else pvp[None, :].astype(np.float64) + 0.5
    before_xy, after_xy = _subdivide(before, config.step_m / res), _subdivide(after, config.step_m / res)
    grid_xy = np.concatenate([before_xy, after_xy[1:]])
    world_xy = frame.cell_to_world(grid_xy - 0.5)
    pvp_index = len(before_xy) - 1
    d = np.diff(world_xy, axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    yaw = np.concatenate([yaw, yaw[-1:]]) if len(yaw) else np.zeros(1)
    target = np.asarray(target_xy, dtype=np.float64)
    yaw[pvp_index] = math.atan2(target[1] - world_xy[pvp_index, 1], target[0] - world_xy[pvp_index, 0])
    poses = np.column_stack([world_xy, (yaw + math.pi) % (2.0 * math.pi) - math.pi])
    return Route(poses, pvp_index, _length_m(world_xy[pvp_index:]), planned)


def _after_pvp(
    walker: _Walker, home: _Home, pvp: NDArray[np.int64], planned_m: float,
    direct: tuple[NDArray[np.float64], float], res: float,
) -> NDArray[np.float64]:
    """The taut polyline (grid units) from the PVP to the start, of length within about a step of ``planned_m``."""
    parts: list[NDArray[np.float64]] = [pvp[None, :].astype(np.float64) + 0.5]
    so_far, cell, to_home = 0.0, pvp, direct
    while True:
        path = walker.leg(cell)
        leg = walker.pull(path)
        leg_m = _poly_length(leg, res)
        onward = home(path[-1])
        if so_far + leg_m + onward[1] > planned_m:
            break
        parts.append(leg)
        so_far += leg_m
        cell, to_home = path[-1], onward

    def total(j: int) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
        part = walker.pull(path[: j + 1]) if j else path[:1].astype(np.float64) + 0.5
        rest, rest_m = home(path[j]) if j else to_home
        return so_far + _poly_length(part, res) + rest_m, part, rest

    # total(0) <= planned < total(len - 1): bisect for the crossing, then take the nearer side.
    lo, hi = 0, len(path) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if total(mid)[0] <= planned_m:
            lo = mid
        else:
            hi = mid
    best = min((total(lo), total(hi)), key=lambda x: abs(x[0] - planned_m))
    return _join([*parts, best[1], best[2]])
