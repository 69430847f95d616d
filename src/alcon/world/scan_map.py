"""Laser scans integrated into a log-odds occupancy grid, then a trinary grid (SPEC §4.1, §4.3).

The true map of a log workspace integrates the log's scans at its corrected poses; the mapped
prior integrates scans at corrupted poses. Both go through :func:`integrate_scans`.

Model [ours; the constants are OctoMap's defaults, Hornung et al. 2013]
-----------------------------------------------------------------------
* Each beam is traced through the exact set of cells its segment crosses (Amanatides & Woo's
  traversal), from the laser's position to ``min(range, usable_range_m)`` along its direction.
* A beam *hits* when its range is below the laser's maximum range and within the usable range:
  its end cell gets ``log_odds_hit`` (ln(0.7 / 0.3) = +0.85, p_hit = 0.7) and every cell before it
  ``log_odds_miss`` (ln(0.4 / 0.6) = -0.41, p_miss = 0.4). A beam that hit nothing (range at or
  beyond the maximum range) or reaches past the usable range only clears: all its cells get
  ``log_odds_miss`` (unless ``no_return_clears`` is off, which skips the beams that hit nothing). A
  range of 0 (no reading) or a non-finite one is skipped.
* Within one scan a cell is updated once, and hits first: near the laser hundreds of beams cross
  the same cells, and a wall seen at a grazing angle would otherwise be erased by the beams that
  pass just in front of it.
* Log-odds are clamped to [``log_odds_min``, ``log_odds_max``] = [-2.0, 3.5] (p 0.12 to 0.97)
  after every update, so a few contrary scans can flip a cell (a door that opened, a person who
  walked by).
* Thresholds: occupied where log-odds > ``occupied_above_log_odds`` (0), free where
  < ``free_below_log_odds`` (0), unknown elsewhere: exactly the cells no beam reached, plus the
  rare cells whose evidence cancels.

Cell coordinates are continuous ``(row, col)`` with cell ``(r, c)`` covering ``[r, r + 1) x [c,
c + 1)`` (the grid module's frame: row 0 = min y). Beams outside the frame are clipped to it; a beam
whose end lies outside marks no hit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid, GridFrame


@dataclass(frozen=True)
class ScanMapConfig:
    """How scans become occupancy (module docstring)."""

    log_odds_hit: float = 0.85
    """Log-odds added to a beam's end cell when it hit: ln(0.7 / 0.3) (OctoMap p_hit 0.7)."""
    log_odds_miss: float = -0.4
    """Log-odds added to a cell a beam passed through: ln(0.4 / 0.6) (OctoMap p_miss 0.4)."""
    log_odds_min: float = -2.0
    """Lower clamp (p 0.12, OctoMap's 0.1192)."""
    log_odds_max: float = 3.5
    """Upper clamp (p 0.97, OctoMap's 0.971)."""
    occupied_above_log_odds: float = 0.0
    """A cell is OCCUPIED when its log-odds exceed this."""
    free_below_log_odds: float = 0.0
    """A cell is FREE when its log-odds are below this."""
    usable_range_m: float = math.inf
    """Beams are used up to this range; a longer beam clears free space up to it and marks no hit."""
    no_return_clears: bool = True
    """Whether a beam that hit nothing clears free space; False skips it (a real laser's "no return"
    is as often glass or a black surface as empty space)."""
    chunk_scans: int = 512
    """Scans set up at a time (bounds the memory of the vectorised beam geometry)."""


def _clip_to_frame(
    p0: NDArray[np.float64], p1: NDArray[np.float64], rows: int, cols: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Liang-Barsky clipping of segments ``p0 -> p1`` (``(..., 2)`` as (row, col)) to ``[0, rows] x [0, cols]``.

    Returns the clipped ends, whether any part lies inside, and whether the end point was kept.
    """
    d = p1 - p0
    t0 = np.zeros(d.shape[:-1])
    t1 = np.ones(d.shape[:-1])
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis, size in ((0, rows), (1, cols)):
            for q_lo, sign in ((p0[..., axis], -1.0), (size - p0[..., axis], 1.0)):
                p = sign * d[..., axis]
                parallel = p == 0
                r = q_lo / p
                outside = parallel & (q_lo < 0)
                t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
                t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
                t1 = np.where(outside, -1.0, t1)
    inside = t0 <= t1
    start = p0 + t0[..., None] * d
    end = p0 + t1[..., None] * d
    return start, end, inside, inside & (t1 >= 1.0)


@njit(cache=True, nogil=True)
def _clear(
    lo: NDArray[np.float32], stamp: NDArray[np.int32], sid: int, i: int, l_miss: float, l_min: float, l_max: float
) -> None:  # pragma: no cover - compiled
    """One miss in flat cell ``i``, unless the scan ``sid`` updated it already (the cold paths;
    the hot loop of :func:`_integrate` spells it out: numba did not inline the call, 1.5x slower)."""
    if stamp[i] != sid:
        stamp[i] = sid
        lo[i] = min(max(lo[i] + l_miss, l_min), l_max)


@njit(cache=True, nogil=True)
def _integrate(
    log_odds: NDArray[np.float32], stamp: NDArray[np.int32], scan_ids: NDArray[np.int64],
    start: NDArray[np.float64], end: NDArray[np.float64], use: NDArray[np.bool_], hit: NDArray[np.bool_],
    l_hit: float, l_miss: float, l_min: float, l_max: float,
) -> None:  # pragma: no cover - compiled
    """Add one chunk of scans (``start``/``end``: ``(scans, beams, 2)`` row/col cell coordinates).

    A beam visits the ``|Δrow| + |Δcol| + 1`` cells of its segment; at each step the axis whose next
    cell edge the segment crosses first is stepped (Amanatides & Woo). The count of steps per axis
    is exact, so rounding may only change which axis goes first at a corner, never where a beam ends.
    """
    rows, cols = log_odds.shape
    lo = log_odds.reshape(-1)
    st = stamp.reshape(-1)
    n_scans, n_beams = use.shape
    for s in range(n_scans):
        sid = np.int32(scan_ids[s])
        # hits first: a cell hit in this scan is not cleared by the other beams of the scan
        for b in range(n_beams):
            if hit[s, b]:
                r, c = int(math.floor(end[s, b, 0])), int(math.floor(end[s, b, 1]))
                if 0 <= r < rows and 0 <= c < cols and st[r * cols + c] != sid:
                    st[r * cols + c] = sid
                    lo[r * cols + c] = min(max(lo[r * cols + c] + l_hit, l_min), l_max)
        for b in range(n_beams):
            if not use[s, b]:
                continue
            y0, x0 = start[s, b, 0], start[s, b, 1]
            y1, x1 = end[s, b, 0], end[s, b, 1]
            r, c = int(math.floor(y0)), int(math.floor(x0))
            er, ec = int(math.floor(y1)), int(math.floor(x1))
            dy, dx = y1 - y0, x1 - x0
            sr = 1 if dy > 0 else -1
            sc = 1 if dx > 0 else -1
            # t along the segment at which the next row / column edge is crossed, and per cell
            if dy != 0:
                t_dr = abs(1.0 / dy)
                t_r = ((r + 1 - y0) if dy > 0 else (y0 - r)) * t_dr
            else:
                t_dr = t_r = math.inf
            if dx != 0:
                t_dc = abs(1.0 / dx)
                t_c = ((c + 1 - x0) if dx > 0 else (x0 - c)) * t_dc
            else:
                t_dc = t_c = math.inf
            nr, nc = abs(er - r), abs(ec - c)
            if 0 <= r < rows and 0 <= c < cols and 0 <= er < rows and 0 <= ec < cols:
                # the whole segment is inside (the frame is convex): flat indices, no bounds checks
                i, di = r * cols + c, sr * cols
                for _ in range(nr + nc):
                    if st[i] != sid:
                        st[i] = sid
                        lo[i] = min(max(lo[i] + l_miss, l_min), l_max)
                    if nc == 0 or (nr != 0 and t_r < t_c):
                        i += di
                        t_r += t_dr
                        nr -= 1
                    else:
                        i += sc
                        t_c += t_dc
                        nc -= 1
                if not hit[s, b]:
                    _clear(lo, st, sid, i, l_miss, l_min, l_max)
                continue
            # a clipped beam starts or ends on the frame's edge, where floor() gives a cell outside
            for _ in range(nr + nc + 1):
                last = nr + nc == 0
                if 0 <= r < rows and 0 <= c < cols and not (last and hit[s, b]):
                    _clear(lo, st, sid, r * cols + c, l_miss, l_min, l_max)
                if last:
                    break
                if nc == 0 or (nr != 0 and t_r < t_c):
                    r += sr
                    t_r += t_dr
                    nr -= 1
                else:
                    c += sc
                    t_c += t_dc
                    nc -= 1


def integrate_scans(
    frame: GridFrame,
    pose_xytheta: ArrayLike,
    ranges_m: ArrayLike,
    beam_angles_rad: ArrayLike,
    max_range_m: float,
    config: ScanMapConfig = ScanMapConfig(),
) -> NDArray[np.float32]:
    """Log-odds ``frame.shape`` (row 0 = min y) of ``n`` scans taken at the laser poses ``pose_xytheta``
    ``(n, 3)`` (x m, y m, heading rad, in the frame's world), ranges ``(n, beams)`` along
    ``beam_angles_rad`` ``(beams,)`` relative to the heading; scans are applied in order."""
    poses = np.asarray(pose_xytheta, dtype=np.float64).reshape(-1, 3)
    ranges = np.asarray(ranges_m)
    angles = np.asarray(beam_angles_rad, dtype=np.float64).ravel()
    if ranges.ndim != 2 or ranges.shape != (poses.shape[0], angles.size):
        raise ValueError(f"ranges must be (scans, beams) = ({poses.shape[0]}, {angles.size}), got {ranges.shape}")
    rows, cols = frame.shape
    log_odds = np.zeros((rows, cols), dtype=np.float32)
    stamp = np.full((rows, cols), -1, dtype=np.int32)
    res = frame.resolution_m
    ox, oy = frame.origin_xy
    reach = min(float(max_range_m), float(config.usable_range_m))
    step = max(1, int(config.chunk_scans))
    for first in range(0, poses.shape[0], step):
        p = poses[first : first + step]
        r = ranges[first : first + step].astype(np.float64)
        pose_ok = np.isfinite(p[:, 0]) & np.isfinite(p[:, 1]) & np.isfinite(p[:, 2])
        use = np.isfinite(r) & (r > 0) & pose_ok[:, None]
        if not config.no_return_clears:
            use &= r < max_range_m
        length = np.where(use, np.minimum(r, reach), 0.0)
        hit = use & (r < max_range_m) & (r <= config.usable_range_m)
        heading = p[:, 2:3] + angles[None, :]
        p0 = np.stack([(p[:, 1] - oy) / res, (p[:, 0] - ox) / res], axis=-1)[:, None, :]
        p0 = np.broadcast_to(np.nan_to_num(p0), (p.shape[0], angles.size, 2))
        p1 = p0 + np.stack([np.sin(heading), np.cos(heading)], axis=-1) * (length / res)[..., None]
        start, end, inside, end_kept = _clip_to_frame(p0, p1, rows, cols)
        _integrate(
            log_odds, stamp, np.arange(first, first + p.shape[0], dtype=np.int64),
            np.ascontiguousarray(start), np.ascontiguousarray(end), use & inside, hit & end_kept,
            float(config.log_odds_hit), float(config.log_odds_miss), float(config.log_odds_min), float(config.log_odds_max),
        )
    return log_odds


def occupancy_grid(log_odds: ArrayLike, frame: GridFrame, config: ScanMapConfig = ScanMapConfig()) -> Grid:
    """The trinary grid of log-odds: OCCUPIED above, FREE below the thresholds, UNKNOWN between."""
    lo = np.asarray(log_odds)
    cells = np.full(lo.shape, UNKNOWN, dtype=np.uint8)
    cells[lo > config.occupied_above_log_odds] = OCCUPIED
    cells[lo < config.free_below_log_odds] = FREE
    return Grid(cells, frame)


def scan_grid(
    frame: GridFrame,
    pose_xytheta: ArrayLike,
    ranges_m: ArrayLike,
    beam_angles_rad: ArrayLike,
    max_range_m: float,
    config: ScanMapConfig = ScanMapConfig(),
) -> Grid:
    """:func:`integrate_scans` then :func:`occupancy_grid`."""
    log_odds = integrate_scans(frame, pose_xytheta, ranges_m, beam_angles_rad, max_range_m, config)
    return occupancy_grid(log_odds, frame, config)
