"""The robot's field of view: a 3.2 m, 40 degree sector with line of sight (SPEC §3, paper).

The robot stands at a cell centre. Every cell whose centre lies inside the sector is tested for
line of sight by sampling rays from the robot every quarter cell; a ray is clear when no sample
before it enters the cell falls in an opaque cell, nor slips between two corner-touching opaque
cells. A cell is seen when the ray to its centre is clear, and an opaque cell also when the ray to
the middle of one of its sides that face the robot is: so walls and solid objects are seen, even
a face flush with a wall at grazing incidence, but hide what lies behind them. The ray samples
depend only on the cell offset, so they are computed once per cell size (:func:`fov_rays`) and
reused for every pose and every grid: the simulator's sensor on the ground truth, and the robot's
own account of what it has seen on its internal map (:mod:`alcon.sim.views`). :class:`FovConfig`
is the robot's camera as a :class:`~alcon.sim.sensing.SensorModel`; :class:`FovSensor`, the
camera on one grid, is a :class:`~alcon.sim.sensing.Sensor`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit
from numpy.typing import NDArray

from alcon.sim.sensing import Sensor, Sighting
from alcon.world.grid import GridFrame


@dataclass(frozen=True)
class FovConfig:
    """Sensor geometry."""

    range_m: float = 3.2
    """Sector radius (paper)."""
    fov_deg: float = 40.0
    """Sector opening angle (paper)."""
    samples_per_cell: int = 4
    """Line-of-sight samples per cell of ray length."""

    def on_grid(self, opaque: NDArray[np.bool_], frame: GridFrame) -> FovSensor:
        """The camera on the opacity ``opaque`` of a grid of ``frame``'s cell size."""
        return FovSensor(opaque, frame.resolution_m, self)


RAY_CHUNK: int = 2048
"""Rays built at a time: bounds the memory of the ray tables' construction on fine grids."""


def _compact(cells: NDArray[np.int16], keep: NDArray[np.bool_]) -> NDArray[np.int16]:
    """Per ray, the kept samples in order, padded with the robot's own cell (0, 0)."""
    out = np.zeros((cells.shape[0], max(1, int(keep.sum(axis=1).max(initial=0))), 2), dtype=np.int16)
    rows, cols = np.nonzero(keep)
    pos = (np.cumsum(keep, axis=1) - 1)[rows, cols]
    out[rows, pos] = cells[rows, cols]
    return out


def _widen(parts: list[NDArray[np.int16]]) -> NDArray[np.int16]:
    """Chunks of :func:`_compact` rows, padded with the robot's own cell to the widest."""
    width = max(p.shape[1] for p in parts)
    return np.concatenate([np.pad(p, ((0, 0), (0, width - p.shape[1]), (0, 0))) for p in parts])


def _ray_samples(ends: NDArray[np.float64], offsets: NDArray[np.int64], n_samples: int) -> tuple[
        NDArray[np.int16], NDArray[np.bool_], NDArray[np.int16], NDArray[np.int16], NDArray[np.bool_]]:
    """Sample cells of the rays to the points ``ends`` of the cells ``offsets`` (samples in the end
    cell replaced by the robot's own cell), which of them differ from the one before, and the two
    side cells of each diagonal slip."""
    t = (np.arange(1, n_samples + 1) / (n_samples + 1))[None, :, None]
    points = ends[:, None, :] * t
    sample_cells = np.floor(points + 0.5).astype(np.int16)
    rows, cols = sample_cells[..., 0], sample_cells[..., 1]  # views: they follow the end cell's reset
    # Where consecutive samples change row and column at once, the ray slips between two
    # corner-touching cells: it is blocked if both are opaque (a one-cell diagonal wall).
    # (Component by component: reductions over an axis of two are slow.)
    prev_r = np.concatenate([np.zeros_like(rows[:, :1]), rows[:, :-1]], axis=1)
    prev_c = np.concatenate([np.zeros_like(cols[:, :1]), cols[:, :-1]], axis=1)
    diagonal = (prev_r != rows) & (prev_c != cols)
    side_a = np.stack([prev_r, cols], axis=-1)
    side_b = np.stack([rows, prev_c], axis=-1)
    is_end = (rows == offsets[:, None, 0]) & (cols == offsets[:, None, 1])
    sample_cells[is_end] = 0  # the end cell itself may be opaque: it is what is seen
    changes = np.ones(sample_cells.shape[:2], dtype=bool)
    changes[:, 1:] = (rows[:, 1:] != rows[:, :-1]) | (cols[:, 1:] != cols[:, :-1])
    return sample_cells, changes, side_a, side_b, diagonal


@dataclass(frozen=True, eq=False)
class RayTable:
    """One ray per offset of :class:`FovRays`, from the robot's cell centre to one point of the
    offset's cell: the cells it crosses before it enters that cell, and where it slips diagonally."""

    samples: NDArray[np.int16]
    """``(n, w, 2)`` per ray, the cells it crosses before its end cell, in order (the first is the
    robot's own), padded with the robot's own cell."""
    sample_counts: NDArray[np.int64]
    """How many of each ray's row of ``samples`` are its own."""
    sides_a: NDArray[np.int16]
    sides_b: NDArray[np.int16]
    """``(n, s, 2)`` each: per ray, the two cells beside each diagonal slip, padded with the robot's own cell."""
    slip_counts: NDArray[np.int64]
    """How many of each ray's rows of ``sides_a`` / ``sides_b`` are its own."""

    @classmethod
    def build(cls, ends: NDArray[np.float64], offsets: NDArray[np.int64], n_samples: int) -> RayTable:
        """The rays to the points ``ends`` (in cells, ``(n, 2)``) of the cells ``offsets``."""
        samples, sample_counts, sides_a, sides_b, slip_counts = [], [], [], [], []
        for i in range(0, max(len(offsets), 1), RAY_CHUNK):
            # Compacted chunk by chunk, so that only one chunk's full samples are held at a time.
            cells, changes, side_a, side_b, slips = _ray_samples(ends[i : i + RAY_CHUNK], offsets[i : i + RAY_CHUNK], n_samples)
            samples.append(_compact(cells, changes))
            sample_counts.append(changes.sum(axis=1))
            sides_a.append(_compact(side_a, slips))
            sides_b.append(_compact(side_b, slips))
            slip_counts.append(slips.sum(axis=1))
        return cls(
            samples=_widen(samples),
            sample_counts=np.concatenate(sample_counts).astype(np.int64),
            sides_a=_widen(sides_a),
            sides_b=_widen(sides_b),
            slip_counts=np.concatenate(slip_counts).astype(np.int64),
        )

    def obstructed(self, padded: NDArray[np.bool_], idx: NDArray[np.int64], base: int | NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether each ray ``idx[k]`` meets an opaque cell of ``padded`` before its end cell, from
        the padded cell(s) at ``base`` in ``padded.ravel()`` (one, or one per ray): one ray's test,
        not yet the sensor's rule (:meth:`FovRays.unseen`)."""
        samples, sides_a, sides_b = _flat_table(self, padded.shape[1], padded.size >= 2**31)
        flat = padded.ravel()
        at = int(base) if np.ndim(base) == 0 else np.asarray(base).astype(samples.dtype)[:, None]
        through = flat[samples[idx] + at].any(axis=1)
        between = (flat[sides_a[idx] + at] & flat[sides_b[idx] + at]).any(axis=1)
        obstructed: NDArray[np.bool_] = np.logical_or(through, between)
        return obstructed


def _flat(cells: NDArray[np.integer], width: int, wide: bool) -> NDArray[np.signedinteger]:
    """Cell offsets ``(..., 2)`` as offsets into a flattened grid ``width`` wide (int64 if ``wide``:
    a grid of 2**31 cells or more, else int32)."""
    out: NDArray[np.signedinteger] = cells[..., 0].astype(np.int64 if wide else np.int32) * width + cells[..., 1]
    return out


@lru_cache(maxsize=16)
def _flat_table(table: RayTable, width: int, wide: bool) -> tuple[NDArray[np.signedinteger], ...]:
    """``table``'s samples and slip sides as flat offsets, built once per grid width: one gather
    per lookup instead of two index arrays, some eight times faster. A few widths are kept, those
    of the grids of one scene (at 0.1 m, 2.7 MB a width for both tables)."""
    return tuple(_flat(t, width, wide) for t in (table.samples, table.sides_a, table.sides_b))


class FovRays:
    """The sector's rays on a grid of one cell size: offsets, bearings and the cells each ray crosses."""

    def __init__(self, resolution_m: float, config: FovConfig = FovConfig()):
        self.config = config
        self.resolution_m = resolution_m
        self.pad = int(math.ceil(config.range_m / resolution_m)) + 1
        """Cells of opaque padding a grid needs so that no ray leaves it (:func:`pad_opacity`)."""
        reach = int(math.floor(config.range_m / resolution_m + 1e-9))
        dr, dc = np.mgrid[-reach : reach + 1, -reach : reach + 1]
        dist_m = np.hypot(dr, dc) * resolution_m
        keep = (dist_m <= config.range_m + 1e-9) & ((dr != 0) | (dc != 0))
        self.offsets: NDArray[np.int64] = np.stack([dr[keep], dc[keep]], axis=-1)
        """``(n, 2)`` cell offsets of the disk of the range (robot cell excluded)."""
        self.angles: NDArray[np.float64] = np.arctan2(dr[keep], dc[keep])  # rows are +y, cols are +x
        """Bearing of each offset (rad, 0 toward +col)."""
        self.distance_m: NDArray[np.float64] = np.hypot(self.offsets[:, 0], self.offsets[:, 1]) * resolution_m
        """Distance from the robot's cell centre to each offset's centre."""
        # Samples strictly between the robot and the ray's end: t in (0, 1).
        n_samples = config.samples_per_cell * (reach + 1)
        centres = self.offsets.astype(np.float64)
        self.centre = RayTable.build(centres, self.offsets, n_samples)
        """The ray to each offset's centre."""
        # Per offset, the middle of its side half a row nearer the robot, then of the one half a
        # column nearer; on the robot's own row (column) there is none, and the centre stands in.
        toward = np.concatenate([np.sign(self.offsets) * [1, 0], np.sign(self.offsets) * [0, 1]])
        self.sides = RayTable.build(np.tile(centres, (2, 1)) - 0.5 * toward, np.tile(self.offsets, (2, 1)), n_samples)
        """The rays to the middle of each offset's two sides facing the robot (ray ``i`` and
        ``n + i`` for offset ``i``), which reach an opaque cell flush with its neighbours however
        shallow the incidence: the ray to its centre enters through a neighbour under 45 degrees."""
        self.across: NDArray[np.int64] = np.tile(self.offsets, (2, 1)) - toward
        """``(2n, 2)`` the cell across each of those sides: the ray's last cell, so it must be clear."""
        self.by_bearing: NDArray[np.int64] = np.argsort(self.angles, kind="stable")
        """Ray indices in order of bearing."""
        self._sorted_angles = self.angles[self.by_bearing]
        self.reach = reach
        self._offset_index = np.full((2 * reach + 1, 2 * reach + 1), -1, dtype=np.int64)
        self._offset_index[self.offsets[:, 0] + reach, self.offsets[:, 1] + reach] = np.arange(len(self.offsets))

    def index_of(self, offsets: NDArray[np.int64]) -> NDArray[np.int64]:
        """Ray index of each ``(n, 2)`` offset; -1 where it lies beyond the range (or is the robot's cell)."""
        d = np.asarray(offsets, dtype=np.int64).reshape(-1, 2)
        inside = (np.abs(d) <= self.reach).all(axis=1)
        idx = np.full(len(d), -1, dtype=np.int64)
        idx[inside] = self._offset_index[d[inside, 0] + self.reach, d[inside, 1] + self.reach]
        return idx

    def in_sector(self, yaw_rad: float, idx: NDArray[np.int64] | None = None) -> NDArray[np.bool_]:
        """Whether each ray (all, or those of ``idx``) lies within the sector facing ``yaw_rad``."""
        half = math.radians(self.config.fov_deg) / 2
        angles = self.angles if idx is None else self.angles[idx]
        delta = np.abs((angles - yaw_rad + math.pi) % (2 * math.pi) - math.pi)
        inside: NDArray[np.bool_] = delta <= half + 1e-9
        return inside

    def sector(self, yaw_rad: float) -> NDArray[np.int64]:
        """Indices of the rays within the sector facing ``yaw_rad``, ascending (``in_sector``'s rays,
        found by bearing in :attr:`by_bearing` and then tested exactly)."""
        half = math.radians(self.config.fov_deg) / 2 + 1e-6
        centre = (yaw_rad + math.pi) % (2 * math.pi) - math.pi
        spans = [(centre - half, centre + half)]
        if centre - half < -math.pi:
            spans.append((centre - half + 2 * math.pi, math.pi))
        if centre + half > math.pi:
            spans.append((-math.pi, centre + half - 2 * math.pi))
        angles = self._sorted_angles
        near = np.concatenate([self.by_bearing[np.searchsorted(angles, a) : np.searchsorted(angles, b, side="right")] for a, b in spans])
        near = np.sort(near)  # np.unique, without its hashing (tens of microseconds on a few hundred rays)
        first = np.ones(len(near), dtype=bool)
        first[1:] = near[1:] != near[:-1]
        near = near[first]
        out: NDArray[np.int64] = near[self.in_sector(yaw_rad, near)]
        return out

    def unseen(self, padded: NDArray[np.bool_], idx: NDArray[np.int64],
               r0: int | NDArray[np.int64], c0: int | NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether the cells of offsets ``idx`` from padded cell(s) ``(r0, c0)`` go unseen on the
        opacity ``padded``: the ray to the centre is obstructed, and for an opaque cell the rays to
        its sides facing the robot are too (the module's rule, SPEC §3)."""
        idx = np.asarray(idx, dtype=np.int64)
        at = np.asarray(r0, dtype=np.int64) * padded.shape[1] + np.asarray(c0, dtype=np.int64)
        base = np.full(idx.shape, int(at)) if at.ndim == 0 else np.ascontiguousarray(np.broadcast_to(at, idx.shape))
        width, wide = padded.shape[1], padded.size >= 2**31
        c_samples, c_sides_a, c_sides_b = _flat_table(self.centre, width, wide)
        s_samples, s_sides_a, s_sides_b = _flat_table(self.sides, width, wide)
        ends, across = _flat_ends(self, width, wide)
        out: NDArray[np.bool_] = _unseen(
            padded.ravel(), idx, base, ends, across,
            c_samples, c_sides_a, c_sides_b, self.centre.sample_counts, self.centre.slip_counts,
            s_samples, s_sides_a, s_sides_b, self.sides.sample_counts, self.sides.slip_counts,
        )
        return out

    def retry_sides(self, padded: NDArray[np.bool_], idx: NDArray[np.int64], base: int | NDArray[np.int64],
                    centre_obstructed: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """:meth:`unseen` from the centre rays' answer ``centre_obstructed`` (:meth:`RayTable.obstructed`,
        ``base`` as there): only the opaque cells those miss are tried through their sides."""
        idx = np.asarray(idx, dtype=np.int64)
        width, wide = padded.shape[1], padded.size >= 2**31
        s_samples, s_sides_a, s_sides_b = _flat_table(self.sides, width, wide)
        ends, across = _flat_ends(self, width, wide)
        out: NDArray[np.bool_] = _retry_sides(
            padded.ravel(), idx, np.ascontiguousarray(np.broadcast_to(np.asarray(base, dtype=np.int64), idx.shape)),
            np.array(centre_obstructed, dtype=np.bool_), ends, across,
            s_samples, s_sides_a, s_sides_b, self.sides.sample_counts, self.sides.slip_counts,
        )
        return out

    def visible(self, padded: NDArray[np.bool_], cell: tuple[int, int], yaw_rad: float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Rays seen from ``cell`` (unpadded) facing ``yaw_rad`` on the padded opacity, and their cells
        (unpadded; the padding itself is never seen)."""
        in_sector = self.sector(yaw_rad)
        r0, c0 = int(cell[0]) + self.pad, int(cell[1]) + self.pad
        seen_idx = in_sector[~self.unseen(padded, in_sector, r0, c0)]
        seen = self.offsets[seen_idx] + (r0, c0)
        rows, cols = padded.shape
        p = self.pad
        inside = (seen[:, 0] >= p) & (seen[:, 0] < rows - p) & (seen[:, 1] >= p) & (seen[:, 1] < cols - p)
        cells: NDArray[np.int64] = seen[inside] - p
        return seen_idx[inside], cells


@njit(cache=True, nogil=True)
def _ray_obstructed(
    flat: NDArray[np.bool_], ray: int, base: int, samples: NDArray[np.signedinteger], sides_a: NDArray[np.signedinteger],
    sides_b: NDArray[np.signedinteger], sample_counts: NDArray[np.int64], slip_counts: NDArray[np.int64],
) -> bool:  # pragma: no cover - compiled
    """:meth:`RayTable.obstructed` for one ray, stopping at the first opaque cell."""
    for j in range(sample_counts[ray]):
        if flat[samples[ray, j] + base]:
            return True
    for j in range(slip_counts[ray]):
        if flat[sides_a[ray, j] + base] and flat[sides_b[ray, j] + base]:
            return True
    return False


@njit(cache=True, nogil=True)
def _seen_by_a_side(
    flat: NDArray[np.bool_], ray: int, base: int, across: NDArray[np.signedinteger],
    s_samples: NDArray[np.signedinteger], s_sides_a: NDArray[np.signedinteger], s_sides_b: NDArray[np.signedinteger],
    s_counts: NDArray[np.int64], s_slips: NDArray[np.int64],
) -> bool:  # pragma: no cover - compiled
    """Whether the opaque end cell of ``ray`` is reached by the ray to one of its sides facing the
    robot (rays ``ray`` and ``n + ray`` of the side table), the cell across that side being clear."""
    n = across.shape[0] // 2
    for side in (ray, ray + n):
        if not flat[across[side] + base] and not _ray_obstructed(flat, side, base, s_samples, s_sides_a, s_sides_b, s_counts, s_slips):
            return True
    return False


@njit(cache=True, nogil=True)
def _retry_sides(
    flat: NDArray[np.bool_], idx: NDArray[np.int64], base: NDArray[np.int64], centre_obstructed: NDArray[np.bool_],
    ends: NDArray[np.signedinteger], across: NDArray[np.signedinteger],
    s_samples: NDArray[np.signedinteger], s_sides_a: NDArray[np.signedinteger], s_sides_b: NDArray[np.signedinteger],
    s_counts: NDArray[np.int64], s_slips: NDArray[np.int64],
) -> NDArray[np.bool_]:  # pragma: no cover - compiled
    """:meth:`FovRays.retry_sides`, compiled (``centre_obstructed`` is updated and returned)."""
    for k in range(idx.shape[0]):
        i, b = idx[k], base[k]
        if not (centre_obstructed[k] and flat[ends[i] + b]):
            continue
        if _seen_by_a_side(flat, i, b, across, s_samples, s_sides_a, s_sides_b, s_counts, s_slips):
            centre_obstructed[k] = False
    return centre_obstructed


@njit(cache=True, nogil=True)
def _unseen(
    flat: NDArray[np.bool_], idx: NDArray[np.int64], base: NDArray[np.int64], ends: NDArray[np.signedinteger],
    across: NDArray[np.signedinteger],
    c_samples: NDArray[np.signedinteger], c_sides_a: NDArray[np.signedinteger], c_sides_b: NDArray[np.signedinteger],
    c_counts: NDArray[np.int64], c_slips: NDArray[np.int64],
    s_samples: NDArray[np.signedinteger], s_sides_a: NDArray[np.signedinteger], s_sides_b: NDArray[np.signedinteger],
    s_counts: NDArray[np.int64], s_slips: NDArray[np.int64],
) -> NDArray[np.bool_]:  # pragma: no cover - compiled
    """:meth:`FovRays.unseen`, compiled: per ray, its centre ray, then :func:`_retry_sides`."""
    obstructed = np.zeros(idx.shape[0], np.bool_)
    for k in range(idx.shape[0]):
        obstructed[k] = _ray_obstructed(flat, idx[k], base[k], c_samples, c_sides_a, c_sides_b, c_counts, c_slips)
    return _retry_sides(flat, idx, base, obstructed, ends, across, s_samples, s_sides_a, s_sides_b, s_counts, s_slips)


@lru_cache(maxsize=8)
def _flat_ends(rays: FovRays, width: int, wide: bool) -> tuple[NDArray[np.signedinteger], NDArray[np.signedinteger]]:
    """``rays``' offsets and the cells across their sides as flat offsets, built once per grid width."""
    return _flat(rays.offsets, width, wide), _flat(rays.across, width, wide)


@lru_cache(maxsize=8)
def fov_rays(resolution_m: float, config: FovConfig = FovConfig()) -> FovRays:
    """The rays of ``config`` at ``resolution_m``, built once per process."""
    return FovRays(resolution_m, config)


def pad_opacity(opaque: NDArray[np.bool_], pad: int) -> NDArray[np.bool_]:
    """``opaque`` with ``pad`` cells of opaque border: outside the map is opaque."""
    padded: NDArray[np.bool_] = np.pad(np.asarray(opaque, dtype=bool), pad, constant_values=True)
    return padded


class FovSensor(Sensor):
    """Line-of-sight sector visibility on a fixed opacity grid."""

    def __init__(self, opaque: NDArray[np.bool_], resolution_m: float, config: FovConfig = FovConfig()):
        self.config = config
        self.resolution_m = resolution_m
        self.rays = fov_rays(float(resolution_m), config)
        # Pad by the range so ray lookups never leave the array; outside the map is opaque.
        self._opaque = pad_opacity(opaque, self.rays.pad)

    @property
    def range_m(self) -> float:
        return self.config.range_m

    @property
    def fov_deg(self) -> float:
        return self.config.fov_deg

    @property
    def nbytes(self) -> int:
        """The padded opacity: one byte a cell, :attr:`FovRays.pad` cells of border on each side."""
        return int(self._opaque.nbytes)

    def line_of_sight(self, from_cells: NDArray[np.int64], to_cells: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether each ``to`` cell is seen from its ``from`` cell, ignoring heading (same rays as the FOV)."""
        d = np.asarray(to_cells, dtype=np.int64) - np.asarray(from_cells, dtype=np.int64)
        idx = self.rays.index_of(d)
        ok = idx >= 0
        out = np.zeros(len(d), dtype=bool)
        if ok.any():
            base = np.asarray(from_cells, dtype=np.int64)[ok] + self.rays.pad
            out[ok] = ~self.rays.unseen(self._opaque, idx[ok], base[:, 0], base[:, 1])
        return out

    def sense(self, cell: tuple[int, int], yaw_rad: float) -> Sighting:
        """The cells seen from the centre of ``cell`` facing ``yaw_rad``, the robot's own first;
        an opaque cell seen is one that stopped a ray."""
        _, seen = self.rays.visible(self._opaque, cell, yaw_rad)
        cells = np.concatenate([np.array([[int(cell[0]), int(cell[1])]]), seen]).astype(np.int64)
        p = self.rays.pad
        hit = self._opaque[cells[:, 0] + p, cells[:, 1] + p]
        hit[0] = False
        return Sighting(cells, hit)

    def sees_any(self, cell: tuple[int, int], yaw_rad: float, cells: NDArray[np.int64]) -> bool:
        """Whether any of ``cells`` is among :meth:`visible_cells` of ``(cell, yaw_rad)``, tested on
        those cells' rays alone."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        rows, cols = self._opaque.shape
        p = self.rays.pad
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < rows - 2 * p) & (cells[:, 1] >= 0) & (cells[:, 1] < cols - 2 * p)
        cells = cells[inside]
        if ((cells[:, 0] == cell[0]) & (cells[:, 1] == cell[1])).any():
            return True  # the robot's own cell is always seen
        idx = self.rays.index_of(cells - np.asarray(cell, dtype=np.int64))
        idx = idx[idx >= 0]
        idx = idx[self.rays.in_sector(yaw_rad, idx)]
        if not len(idx):
            return False
        r0, c0 = int(cell[0]) + p, int(cell[1]) + p
        return bool((~self.rays.unseen(self._opaque, idx, r0, c0)).any())
