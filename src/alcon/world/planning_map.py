"""A robot's internal map on the planning grid, kept up to date a block at a time (SPEC §14).

[ours] The planning frame is placed at the first map: the lattice through the internal map's
origin (:func:`~alcon.world.resample.lattice_frame`) that covers the internal and the prior map.
An internal map that later outgrows it grows the frame by whole cells plus a margin. Each update
resamples (:mod:`alcon.world.resample`: occupied wins; free where free evidence and nothing
occupied) only the block of the internal map that changed since the last one; a map in another
frame, or a grown planning frame, is resampled whole. The known box (:class:`~alcon.world.grid.KnownBox`)
grows with what is written, as the simulator's internal map keeps it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alcon.world.grid import FREE, UNKNOWN, Grid, GridFrame, KnownBox
from alcon.world.occupancy import OccupancyMap
from alcon.world.resample import covering_cells, extent_xy, lattice_frame, resample_masks, same_frame, sub_frame


def changed_rows(old: NDArray[np.int8], new: NDArray[np.int8]) -> tuple[int, int] | None:
    """A half-open range of rows holding every cell in which two maps of one shape differ (None:
    they are equal), found eight cells at a time: it may reach one row further than the last
    difference, to the end of its 8-cell word."""
    a, b = np.ascontiguousarray(old).reshape(-1), np.ascontiguousarray(new).reshape(-1)
    n = a.size - a.size % 8
    where = np.flatnonzero(a[:n].view(np.uint64) != b[:n].view(np.uint64)) * 8
    tail = np.flatnonzero(a[n:] != b[n:]) + n
    if not len(where) and not len(tail):
        return None
    width = old.shape[1]
    first = int(where[0]) if len(where) else int(tail[0])
    last = int(tail[-1]) if len(tail) else int(where[-1]) + 7
    return first // width, min(last // width, old.shape[0] - 1) + 1


class PlanningMap:
    """The internal map on a planning grid of ``resolution_m`` cells."""

    def __init__(self, resolution_m: float, frame_margin_m: float):
        self.resolution_m = resolution_m
        """Cell size (m) of the planning grid."""
        self.frame_margin_m = frame_margin_m
        """Margin (m) added around the frame when the internal map outgrows it."""
        self.grid: Grid | None = None
        """The planning grid (a live array), None until the frame is placed (:meth:`fit`)."""
        self.known = KnownBox((0, 0))
        """The bounding box of the cells known so far."""
        self._raw: NDArray[np.int8] | None = None  # the internal map of the last update
        self._raw_frame: GridFrame | None = None

    @property
    def frame(self) -> GridFrame:
        assert self.grid is not None, "the frame is placed by fit"
        return self.grid.frame

    def fit(self, m: OccupancyMap, cover: OccupancyMap) -> tuple[int, int] | None:
        """Place the frame at the first internal map ``m`` (covering ``cover`` too: the prior map),
        or grow it when ``m`` outgrows it. Returns the shift (rows, cols) of the old cells in the
        new frame when the frame was placed ((0, 0)) or grown, None when it stands."""
        res = self.resolution_m
        lo, hi = extent_xy(m.frame)
        if self.grid is None:
            plo, phi = extent_xy(cover.frame)
            frame = lattice_frame((min(lo[0], plo[0]), min(lo[1], plo[1])), (max(hi[0], phi[0]), max(hi[1], phi[1])),
                                  res, m.frame.origin_xy)
            self._place(frame)
            return 0, 0
        flo, fhi = extent_xy(self.grid.frame)
        tol = 1e-6 * res
        if lo[0] >= flo[0] - tol and lo[1] >= flo[1] - tol and hi[0] <= fhi[0] + tol and hi[1] <= fhi[1] + tol:
            return None
        g, old = self.frame_margin_m, self.grid.frame
        frame = lattice_frame((min(lo[0], flo[0]) - g, min(lo[1], flo[1]) - g), (max(hi[0], fhi[0]) + g, max(hi[1], fhi[1]) + g),
                              res, old.origin_xy)
        self._place(frame)
        return (int(round((old.origin_xy[1] - frame.origin_xy[1]) / res)),
                int(round((old.origin_xy[0] - frame.origin_xy[0]) / res)))

    def _place(self, frame: GridFrame) -> None:
        self.grid = Grid(np.full(frame.shape, UNKNOWN, dtype=np.uint8), frame)
        self._raw = None  # the next update resamples the whole map

    def resample(self, m: OccupancyMap) -> NDArray[np.uint8]:
        """All of a map (the prior) on the planning grid."""
        return resample_masks(*m.masks(), m.frame, self.frame)

    def update(self, m: OccupancyMap) -> None:
        """Resample the internal map ``m`` onto the planning grid: all of it when its frame (or
        the planning frame) changed, else the block that changed since the last update."""
        assert self.grid is not None, "the frame is placed by fit"
        plan = self.grid.frame
        if self._raw is not None and self._raw_frame is not None and same_frame(self._raw_frame, m.frame):
            band_rows = changed_rows(self._raw, m.data)
            if band_rows is None:
                return
            band = slice(band_rows[0], band_rows[1])
            changed = self._raw[band] != m.data[band]
            rows_any: NDArray[np.bool_] = np.any(changed, axis=1)
            cols_any: NDArray[np.bool_] = np.any(changed, axis=0)
            rows = (band.start + int(np.argmax(rows_any)), band.start + len(rows_any) - int(np.argmax(rows_any[::-1])))
            cols = (int(np.argmax(cols_any)), len(cols_any) - int(np.argmax(cols_any[::-1])))
            self._raw[rows[0] : rows[1], cols[0] : cols[1]] = m.data[rows[0] : rows[1], cols[0] : cols[1]]
        else:
            self.grid.cells[:] = UNKNOWN
            self.known = KnownBox(plan.shape)
            self._raw = m.data.copy()
            self._raw_frame = m.frame
            rows, cols = (0, m.frame.shape[0]), (0, m.frame.shape[1])
        dst_rows, dst_cols = covering_cells(m.frame, plan, rows, cols)
        if dst_rows[1] <= dst_rows[0] or dst_cols[1] <= dst_cols[0]:
            return
        src_rows, src_cols = covering_cells(plan, m.frame, dst_rows, dst_cols)
        src, dst = sub_frame(m.frame, src_rows, src_cols), sub_frame(plan, dst_rows, dst_cols)
        block = m.cells((src_rows, src_cols)) if same_frame(src, dst) else resample_masks(*m.masks((src_rows, src_cols)), src, dst)
        self.grid.cells[dst_rows[0] : dst_rows[1], dst_cols[0] : dst_cols[1]] = block
        self.known.add_block(block != UNKNOWN, (dst_rows[0], dst_cols[0]))

    def map_cell_centre(self, m: OccupancyMap, cell: tuple[int, int]) -> tuple[float, float]:
        """The centre (m) of the internal map's cell for a planning cell: of its cells inside the
        planning cell, the free one nearest the planning cell's centre (ties: the first by row,
        then column), else the one holding that centre."""
        plan = self.frame
        centre = plan.cell_to_world(cell)
        if same_frame(plan, m.frame):
            return float(centre[0]), float(centre[1])
        rows, cols = covering_cells(plan, m.frame, (cell[0], cell[0] + 1), (cell[1], cell[1] + 1))
        if rows[1] > rows[0] and cols[1] > cols[0]:
            free = np.argwhere(m.cells((rows, cols)) == FREE) + (rows[0], cols[0])
            if len(free):
                xy = m.frame.cell_to_world(free)
                # Nearest, in map cells; ties (a centre on a cell corner) go to the first in row order.
                d2 = np.round((((xy - centre) / m.frame.resolution_m) ** 2).sum(axis=1), 6)
                k = int(np.argmin(d2))
                return float(xy[k, 0]), float(xy[k, 1])
        own = m.frame.world_to_cell(centre)
        x, y = m.frame.cell_to_world(own)
        return float(x), float(y)
