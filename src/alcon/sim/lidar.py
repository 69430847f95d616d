"""A 360 degree lidar: per-beam ranges, and the cells its beams cross (SPEC §4.1).

The mapped prior casts a scan (``lidar_range_m`` 10 m, 0.5 degree beams) at each true pose of the
earlier route on the prior-time truth, and integrates the ranges at the estimated poses. Each
beam is a line marched cell by cell (exact grid traversal, Amanatides & Woo 1987): it enters every
cell the line crosses, so it never slips past the corner of a wall. Where the line passes exactly
through a cell corner it touches the two cells beside the corner as well as the one across, and
the first opaque one of them stops it (those beside first, the one across the row before the one
across the column). The lidar's own cell never blocks, and beyond the grid nothing does: a beam
that leaves the grid returns no hit. A range is measured from the pose to where the beam enters
the opaque cell; a beam that hits nothing within the range returns the range and no hit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from alcon.errors import AlconError
from alcon.sim.sensing import Sensor, Sighting
from alcon.world.grid import GridFrame

CORNER_EPS: float = 1e-9
"""Cells of beam length within which the next row and column crossings are one: a corner."""

LEAP_MIN_CELLS: int = 3
"""A scan's beam leaps through free space from cells at least this far (chessboard) from any
opaque cell (:func:`_march`): on a building floor it visits some four times fewer cells."""

_NONE, _HIT, _TARGET = 0, 1, 2  # how a march ends: nothing hit, an opaque cell, the target cell


@dataclass(frozen=True)
class LidarConfig:
    """The lidar's geometry (SPEC §4.1), a :class:`~alcon.sim.sensing.SensorModel`."""

    range_m: float = 10.0
    """Beam range, ``lidar_range_m`` (SPEC §4.1)."""
    beam_step_deg: float = 0.5
    """Angle between neighbouring beams (SPEC §4.1): 720 beams all round."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.range_m) and self.range_m > 0):
            raise AlconError(f"lidar range must be a finite number > 0 m, got {self.range_m}")
        beams = 360.0 / self.beam_step_deg if self.beam_step_deg > 0 else math.nan
        if not (math.isfinite(beams) and abs(beams - round(beams)) < 1e-9 and round(beams) >= 1):
            raise AlconError(f"lidar beam step must divide 360 degrees, got {self.beam_step_deg}")

    @property
    def fov_deg(self) -> float:
        """All round."""
        return 360.0

    @property
    def n_beams(self) -> int:
        """Beams of a scan."""
        return int(round(360.0 / self.beam_step_deg))

    def beam_angles_rad(self) -> NDArray[np.float64]:
        """``(n_beams,)`` each beam's bearing from the heading: beam 0 along it, counter-clockwise."""
        out: NDArray[np.float64] = 2.0 * math.pi * np.arange(self.n_beams) / self.n_beams
        return out

    def on_grid(self, opaque: NDArray[np.bool_], frame: GridFrame) -> Lidar:
        """The lidar on the opacity ``opaque`` of the grid ``frame`` places."""
        return Lidar(opaque, frame, self)


@dataclass(frozen=True, eq=False)
class LidarScan:
    """Scans from ``n`` poses (beams as :meth:`LidarConfig.beam_angles_rad`)."""

    range_m: NDArray[np.float64]
    """``(n, n_beams)`` distance from the pose to the first opaque cell; the range where none."""
    hit: NDArray[np.bool_]
    """``(n, n_beams)`` whether the beam hit an opaque cell within the range."""


class Lidar(Sensor):
    """The lidar on one opacity grid (occupied cells and solid objects block)."""

    def __init__(self, opaque: NDArray[np.bool_], frame: GridFrame, config: LidarConfig = LidarConfig()):
        opaque = np.ascontiguousarray(opaque, dtype=np.bool_)
        if opaque.shape != tuple(frame.shape):
            raise ValueError(f"opacity of shape {opaque.shape} on a frame of shape {frame.shape}")
        self.config = config
        self.frame = frame
        self.resolution_m = frame.resolution_m
        self._opaque = opaque
        self._clear = _chessboard_clearance(opaque)
        self._reach = config.range_m / frame.resolution_m  # the range in cells
        self._angles = config.beam_angles_rad()

    @property
    def range_m(self) -> float:
        return self.config.range_m

    @property
    def fov_deg(self) -> float:
        return self.config.fov_deg

    @property
    def nbytes(self) -> int:
        """Its copy of the opacity and each cell's distance to it, one byte a cell each."""
        return int(self._opaque.nbytes + self._clear.nbytes)

    def scan(self, world_poses: ArrayLike) -> LidarScan:
        """The scans from ``(n, 3)`` world poses (x m, y m, yaw rad), each inside the grid."""
        poses = np.asarray(world_poses, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"poses must be an (n, 3) array of x, y, yaw, got shape {poses.shape}")
        at = self.frame.world_to_float_cell(poses[:, :2]) + 0.5  # cell (r, c) spans [r, r + 1)
        rows, cols = self._opaque.shape
        inside = np.isfinite(poses).all(axis=1) & (at[:, 0] >= 0) & (at[:, 0] < rows) & (at[:, 1] >= 0) & (at[:, 1] < cols)
        if not inside.all():
            raise ValueError(f"pose {poses[~inside][0].tolist()} lies off the lidar's grid")
        t_cells, hit = _scan(self._opaque, self._clear, np.ascontiguousarray(at[:, 0]), np.ascontiguousarray(at[:, 1]),
                             np.ascontiguousarray(poses[:, 2]), self._angles, self._reach)
        range_m = np.where(hit, t_cells * self.resolution_m, self.config.range_m)
        return LidarScan(range_m, hit)

    def sense(self, cell: tuple[int, int], yaw_rad: float) -> Sighting:
        """The cells the beams cross from the centre of ``cell``, each once (the own cell first),
        the opaque cells they stopped at marked hit."""
        r, c = int(cell[0]), int(cell[1])
        # A beam crosses at most reach * sqrt(2) + 2 cell edges, and enters 3 cells at a corner (two
        # crossings at once): at most 2.13 * reach + 3 cells.
        per_beam = 3 * (int(math.ceil(self._reach)) + 2)
        buffer = np.empty((len(self._angles) * per_beam, 2), dtype=np.int64)
        n = _trace(self._opaque, r + 0.5, c + 0.5, float(yaw_rad), self._angles, self._reach, buffer)
        cols = self._opaque.shape[1]
        flat = np.unique(buffer[:n, 0] * cols + buffer[:n, 1])
        flat = flat[flat != r * cols + c]
        cells = np.concatenate([np.array([[r, c]], dtype=np.int64), np.stack([flat // cols, flat % cols], axis=-1)])
        hit = self._opaque[cells[:, 0], cells[:, 1]]
        hit[0] = False
        return Sighting(cells, hit)

    def line_of_sight(self, from_cells: NDArray[np.int64], to_cells: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether a beam from each ``from`` cell's centre to its ``to`` cell's centre, within the
        range, reaches that cell before any other opaque cell."""
        frm = np.asarray(from_cells, dtype=np.int64).reshape(-1, 2)
        to = np.asarray(to_cells, dtype=np.int64).reshape(-1, 2)
        if frm.shape != to.shape:
            raise ValueError(f"{len(frm)} from cells for {len(to)} to cells")
        out: NDArray[np.bool_] = _sight_lines(self._opaque, frm, to, self._reach)
        return out


def _chessboard_clearance(opaque: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """Each cell's chessboard distance (cells) to the nearest opaque cell, at most 255."""
    if not opaque.any():
        return np.full(opaque.shape, 255, dtype=np.uint8)
    distance = ndimage.distance_transform_cdt(~opaque, metric="chessboard")
    out: NDArray[np.uint8] = np.minimum(distance, 255).astype(np.uint8)
    return out


@njit(cache=True, nogil=True)
def _enter(opaque: NDArray[np.bool_], r: int, c: int, target_r: int, target_c: int,
           cells: NDArray[np.int64], n: int) -> tuple[int, int]:  # pragma: no cover - compiled
    """A beam touches cell ``(r, c)`` (inside the grid): recorded in ``cells`` when it has room;
    how the march ends there, and the count recorded."""
    if n < cells.shape[0]:
        cells[n, 0] = r
        cells[n, 1] = c
        n += 1
    if r == target_r and c == target_c:
        return _TARGET, n
    if opaque[r, c]:
        return _HIT, n
    return _NONE, n


@njit(cache=True, nogil=True)
def _crossings(y0: float, x0: float, dy: float, dx: float, dt_r: float, dt_c: float,
               t: float) -> tuple[int, int, float, float]:  # pragma: no cover - compiled
    """Where the traversal stands at length ``t`` of the beam from ``(y0, x0)`` along ``(dy, dx)``
    (``dt_r``, ``dt_c``: the lengths between row and column crossings): its cell, and the
    lengths of its next row and column crossings."""
    y, x = y0 + t * dy, x0 + t * dx
    r, c = int(math.floor(y)), int(math.floor(x))
    t_r = t + (r + 1 - y) * dt_r if dy > 0 else (t + (y - r) * dt_r if dy < 0 else math.inf)
    t_c = t + (c + 1 - x) * dt_c if dx > 0 else (t + (x - c) * dt_c if dx < 0 else math.inf)
    return r, c, t_r, t_c


@njit(cache=True, nogil=True)
def _march(opaque: NDArray[np.bool_], clear: NDArray[np.uint8], y0: float, x0: float, dy: float, dx: float,
           reach: float, target_r: int, target_c: int, cells: NDArray[np.int64],
           n: int) -> tuple[float, int, int]:  # pragma: no cover - compiled
    """One beam from the point ``(y0, x0)`` (in cells: cell ``(r, c)`` spans ``[r, r + 1)``) along
    the unit direction ``(dy, dx)`` for ``reach`` cells: the length at which it ends, how it ends
    (:data:`_HIT`, :data:`_TARGET` or :data:`_NONE`), and the count of cells recorded.

    With ``clear`` (each cell's chessboard distance to the nearest opaque cell; empty for none) the
    beam leaps through free squares: from a cell ``k`` away from any opaque cell, every cell within
    ``k - 1`` of it is free, so the next ``k - 1.5`` cells of length touch only free cells and land
    half a cell inside the square, where the traversal resumes as it would have gone on. Only for
    beams that neither record nor seek a target."""
    rows, cols = opaque.shape
    leaps = clear.shape[0] > 0
    tracks = cells.shape[0] > 0 or target_r >= 0  # else a cell's one question is whether it is opaque
    step_r, step_c = (dy > 0) - (dy < 0), (dx > 0) - (dx < 0)
    dt_r = 1.0 / abs(dy) if dy != 0 else math.inf
    dt_c = 1.0 / abs(dx) if dx != 0 else math.inf
    r, c, t_r, t_c = _crossings(y0, x0, dy, dx, dt_r, dt_c, 0.0)
    if r == target_r and c == target_c:
        return 0.0, _TARGET, n
    t = 0.0
    while True:
        if leaps and clear[r, c] >= LEAP_MIN_CELLS:
            t += clear[r, c] - 1.5
            if t >= reach:
                return reach, _NONE, n
            r, c, t_r, t_c = _crossings(y0, x0, dy, dx, dt_r, dt_c, t)
            if r < 0 or r >= rows or c < 0 or c >= cols:
                return reach, _NONE, n
            continue
        if t_r + CORNER_EPS < t_c:
            t = t_r
            if t > reach:
                return reach, _NONE, n
            r += step_r
            t_r += dt_r
            if r < 0 or r >= rows:
                return reach, _NONE, n
        elif t_c + CORNER_EPS < t_r:
            t = t_c
            if t > reach:
                return reach, _NONE, n
            c += step_c
            t_c += dt_c
            if c < 0 or c >= cols:
                return reach, _NONE, n
        else:
            t = min(t_r, t_c)
            if t > reach:
                return reach, _NONE, n
            nr, nc = r + step_r, c + step_c
            if 0 <= nr < rows:
                if not tracks:
                    if opaque[nr, c]:
                        return t, _HIT, n
                else:
                    end, n = _enter(opaque, nr, c, target_r, target_c, cells, n)
                    if end != _NONE:
                        return t, end, n
            if 0 <= nc < cols:
                if not tracks:
                    if opaque[r, nc]:
                        return t, _HIT, n
                else:
                    end, n = _enter(opaque, r, nc, target_r, target_c, cells, n)
                    if end != _NONE:
                        return t, end, n
            r, c = nr, nc
            t_r += dt_r
            t_c += dt_c
            if r < 0 or r >= rows or c < 0 or c >= cols:
                return reach, _NONE, n
        if not tracks:
            if opaque[r, c]:
                return t, _HIT, n
        else:
            end, n = _enter(opaque, r, c, target_r, target_c, cells, n)
            if end != _NONE:
                return t, end, n


@njit(cache=True, nogil=True)
def _scan(opaque: NDArray[np.bool_], clear: NDArray[np.uint8], ys: NDArray[np.float64], xs: NDArray[np.float64],
          yaws: NDArray[np.float64], angles: NDArray[np.float64],
          reach: float) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:  # pragma: no cover - compiled
    """Every beam of every pose: the length (cells) at which it hits, and whether it does."""
    n, m = ys.shape[0], angles.shape[0]
    length = np.empty((n, m), np.float64)
    hit = np.empty((n, m), np.bool_)
    none = np.empty((0, 2), np.int64)
    for i in range(n):
        for k in range(m):
            a = yaws[i] + angles[k]
            t, end, _ = _march(opaque, clear, ys[i], xs[i], math.sin(a), math.cos(a), reach, -1, -1, none, 0)
            length[i, k] = t
            hit[i, k] = end == _HIT
    return length, hit


@njit(cache=True, nogil=True)
def _trace(opaque: NDArray[np.bool_], y: float, x: float, yaw: float, angles: NDArray[np.float64], reach: float,
           cells: NDArray[np.int64]) -> int:  # pragma: no cover - compiled
    """Every beam from ``(y, x)`` facing ``yaw``, the cells each touches recorded in ``cells``: their count."""
    n = 0
    no_leaps = np.empty((0, 0), np.uint8)
    for k in range(angles.shape[0]):
        a = yaw + angles[k]
        _, _, n = _march(opaque, no_leaps, y, x, math.sin(a), math.cos(a), reach, -1, -1, cells, n)
    return n


@njit(cache=True, nogil=True)
def _sight_lines(opaque: NDArray[np.bool_], frm: NDArray[np.int64], to: NDArray[np.int64],
                 reach: float) -> NDArray[np.bool_]:  # pragma: no cover - compiled
    """:meth:`Lidar.line_of_sight`, compiled."""
    out = np.zeros(frm.shape[0], np.bool_)
    none = np.empty((0, 2), np.int64)
    no_leaps = np.empty((0, 0), np.uint8)
    for i in range(frm.shape[0]):
        d_r, d_c = float(to[i, 0] - frm[i, 0]), float(to[i, 1] - frm[i, 1])
        length = math.hypot(d_r, d_c)
        if length > reach + CORNER_EPS:
            continue
        if length == 0.0:
            out[i] = True
            continue
        _, end, _ = _march(opaque, no_leaps, frm[i, 0] + 0.5, frm[i, 1] + 0.5, d_r / length, d_c / length, length + 1.0,
                           int(to[i, 0]), int(to[i, 1]), none, 0)
        out[i] = end == _TARGET
    return out
