"""Place everyday objects by room type without ever cutting the robot's free space apart.

:func:`furnish` adds objects from the packaged table (:mod:`alcon.world.object_table`) to a
workspace; the procedural generator (:mod:`alcon.world.generator`) places its fixtures and
furniture through the same :class:`Placer`.

Placement rules [ours]
----------------------
* A solid object is an axis-aligned box of whole cells (its table size rounded to cells, rotated by
  0 or 90 degrees) lying entirely on FREE cells of one room (``room_ids == id``; door cells of
  another room or of no room are never covered). It becomes OCCUPIED in the grid and keeps its room
  id in ``room_ids``, like the shared maps' fixtures. Its ``WorldObject`` box is exactly that block
  of cells, so ``Workspace.object_cells`` gives back the cells that were filled.
* Positions against a wall are preferred: among the legal positions, those whose four side strips
  (the cells right next to the box, corners excluded) hold at least as many OCCUPIED cells as the
  box's shorter side has cells, i.e. at least a short side's length of contact with a wall or with
  other furniture. Only when none of those is accepted is any legal position taken.
* A non-solid object (microwave, coffee machine) is put on top of a solid "support" object of the
  same room (:data:`SUPPORT_LABELS`), inside its box and not overlapping another non-solid object;
  it does not change the grid.
* Room types choose what is placed: the type's table weight ``w`` (0, 1, 2) gives a draw
  probability proportional to ``w**2`` (a rare object is a quarter as likely as a typical one);
  an object that is not ``multiple`` is never placed twice in a room (objects already in the map
  count); a type that did not fit is not drawn again for that room.

Connectivity invariant and why a local check suffices
-----------------------------------------------------
Let ``M`` be the main 8-connected component of ``traversable_mask(grid)`` before a placement
(ground truth: unknown blocks, robot radius 0.18 m). A new solid box removes exactly the cells of
``M`` whose centre lies closer than the robot radius to a box cell (``L``); nothing is gained. A
placement is accepted only if ``M' = M - L`` is still one component and every room that had cells
of ``M`` keeps at least one. So the robot can still reach every place it could reach before except
the cells next to the new box: no door is ever blocked and nothing is cut off.

The connectivity of ``M'`` is decided in a window ``W``: the box grown by the radius (in cells,
rounded up) plus :data:`CONNECTIVITY_MARGIN_M`. Label the 8-components of ``M ∩ W`` and of
``M' ∩ W``; accept iff every component of ``M ∩ W`` keeps cells and contains exactly one component
of ``M' ∩ W``. This is sufficient: take two cells of ``M'`` and a path between them in ``M``. Its
pieces outside ``W`` are unchanged (``L`` lies inside ``W``); a piece inside ``W`` runs within one
component ``C`` of ``M ∩ W`` and starts and ends either at the path's ends (cells of ``M'``) or on the
outermost ring of ``W``, which ``L`` never reaches, so both ends are in ``C - L``, which is connected
inside ``W``; replace the piece by a path there. The check is conservative (it may refuse a box whose
two sides are joined only by a loop larger than the window; the placer then tries elsewhere) and
costs two labellings of a window of a few thousand cells, independent of the map size. The tracked
``M`` is updated in place after each accepted box, so the global traversability is computed once.

Free space the robot cannot reach
---------------------------------
The shared maps keep free exactly the cells within 0.3 m of the main component and 4-connected to it
(data README §1.6). Furniture can cut off slivers (a gap behind a bed); those cells, if they were
reachable before, become OCCUPIED with room id 0, as the maps do for unreachable pockets. Free
cells that were already unreachable in the input are left alone. This never changes ``M``: a cell 8-
adjacent to a cell of ``M`` is always within the band and 4-connected to it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from alcon.errors import AlconError
from alcon.world.grid import FREE, OCCUPIED, Grid
from alcon.world.object_table import ObjectType, load_object_table, table_room_type
from alcon.world.traversability import (
    EIGHT_CONNECTED,
    ROBOT_RADIUS_M,
    main_component,
    traversable_mask,
)
from alcon.world.workspace import Workspace, WorldObject

SUPPORT_LABELS: frozenset[str] = frozenset(
    {"kitchen counter", "dining table", "desk", "dresser", "shelving unit", "side table"}
)
"""Solid objects a non-solid object may stand on."""

REACH_BAND_M: float = 0.3
"""Free cells farther than this from the main traversable component are unreachable (README §1.6)."""

CONNECTIVITY_MARGIN_M: float = 1.5
"""Extra margin (m) of the local connectivity window around the box and its clearance ring."""

WINDOW_HALF_M: float = 4.0
"""Rooms larger than this around a random anchor are searched in an anchor window of this half-size."""

DEFAULT_OBJECTS_PER_ROOM: tuple[int, int] = (1, 3)
DEFAULT_AREA_PER_OBJECT_M2: float = 20.0
DEFAULT_REGION_SIZE_M: float = 8.0
DEFAULT_MAX_TRIES: int = 8

_EPS = 1e-9


def _integral(mask: NDArray[np.bool_]) -> NDArray[np.int32]:
    """Summed-area table with a zero first row and column, shape ``(H + 1, W + 1)``."""
    out = np.zeros((mask.shape[0] + 1, mask.shape[1] + 1), dtype=np.int32)
    np.cumsum(mask, axis=0, dtype=np.int32, out=out[1:, 1:])
    np.cumsum(out[1:, 1:], axis=1, out=out[1:, 1:])
    return out


def _box_sums(sat: NDArray[np.int32], h: int, w: int) -> NDArray[np.int32]:
    """Sum over every ``h`` x ``w`` box; ``[i, j]`` is the box with top-left cell ``(i, j)``."""
    return sat[h:, w:] - sat[:-h, w:] - sat[h:, :-w] + sat[:-h, :-w]


def reachable_free(cells: NDArray[np.uint8], main: NDArray[np.bool_], resolution_m: float) -> NDArray[np.bool_]:
    """Free cells within :data:`REACH_BAND_M` of ``main`` and 4-connected to it through such cells."""
    out = np.zeros(cells.shape, dtype=bool)
    if not main.any():
        return out
    band = int(math.floor(REACH_BAND_M / resolution_m + _EPS))
    rows = np.flatnonzero(main.any(axis=1))
    cols = np.flatnonzero(main.any(axis=0))
    r0, r1 = max(rows[0] - band - 1, 0), min(rows[-1] + band + 2, cells.shape[0])
    c0, c1 = max(cols[0] - band - 1, 0), min(cols[-1] + band + 2, cells.shape[1])
    m = main[r0:r1, c0:c1]
    near = ndimage.distance_transform_edt(~m) * resolution_m <= REACH_BAND_M + _EPS
    lab, _ = ndimage.label(near & (cells[r0:r1, c0:c1] == FREE))
    # M is 8-connected and every 8-neighbour of a cell of M is free, so M lies in one 4-component.
    first = np.flatnonzero(m)[0]
    out[r0:r1, c0:c1] = lab == lab.flat[first]
    return out


def _stochastic_round(x: float, rng: np.random.Generator) -> int:
    base = math.floor(x)
    return int(base + (rng.random() < x - base))


class Placer:
    """Mutable placement state over one workspace, shared by :func:`furnish` and the generator.

    ``regions`` gives the region id of each cell (rooms, or pseudo-regions for maps without rooms);
    objects are placed on free cells of one region. The room check (every room keeps a traversable
    cell) uses ``ws.room_ids`` when the workspace has rooms.
    """

    def __init__(self, ws: Workspace, regions: NDArray[np.int32], *, clean_all: bool = False) -> None:
        grid = ws.grid
        self.frame = grid.frame
        self.res = grid.resolution_m
        self.cells = grid.cells.copy()
        self.has_rooms = bool(ws.rooms) and ws.room_ids is not None
        self.room_ids = None if ws.room_ids is None else np.array(ws.room_ids, dtype=np.int32, copy=True)
        self.regions = np.asarray(regions, dtype=np.int32)
        self.main = main_component(traversable_mask(grid))
        self.reach0 = None if clean_all else reachable_free(self.cells, self.main, self.res)
        self.room_main: NDArray[np.int64] | None = None
        if self.has_rooms and self.room_ids is not None:  # has_rooms implies room_ids; the second test narrows its type
            n = max(len(ws.rooms), int(self.room_ids.max(initial=0))) + 1
            self.room_main = np.bincount(self.room_ids[self.main], minlength=n).astype(np.int64)
        self.n_regions = int(self.regions.max(initial=0))
        self.slices = ndimage.find_objects(self.regions, max_label=self.n_regions)
        self.objects: list[WorldObject] = list(ws.objects)
        self.n_input = len(ws.objects)
        self.by_region: dict[int, list[WorldObject]] = {}
        for obj in ws.objects:
            rid = self._region_of(obj)
            if rid:
                self.by_region.setdefault(rid, []).append(obj)
        self.radius_cells = ROBOT_RADIUS_M / self.res
        reach = int(math.ceil(self.radius_cells - _EPS))
        self.margin = reach + max(1, int(round(CONNECTIVITY_MARGIN_M / self.res)))
        self.half = max(1, int(round(WINDOW_HALF_M / self.res)))
        self._anchors: dict[int, NDArray[np.int64]] = {}

    # ---------------------------------------------------------------------------------- helpers

    def _region_of(self, obj: WorldObject) -> int:
        if self.has_rooms and obj.room is not None:
            return int(obj.room)
        rc = self.frame.world_to_cell(np.asarray(obj.center_xy))
        if not self.frame.contains(rc):
            return 0
        return int(self.regions[rc[0], rc[1]])

    def free_area_m2(self) -> NDArray[np.float64]:
        """Free floor (m²) per region id (index 0: outside regions)."""
        counts = np.bincount(self.regions[self.cells == FREE], minlength=self.n_regions + 1)
        return np.asarray(counts * self.res**2, dtype=np.float64)

    def _cells_of(self, size_m: float) -> int:
        return max(1, int(round(size_m / self.res)))

    def _window(self, rng: np.random.Generator, rid: int, sl: tuple[slice, slice]) -> tuple[int, int, int, int]:
        r0, r1, c0, c1 = sl[0].start, sl[0].stop, sl[1].start, sl[1].stop
        span = 2 * self.half + 1
        if r1 - r0 <= span and c1 - c0 <= span:
            return r0, r1, c0, c1
        idx = self._anchors.get(rid)
        if idx is None:
            idx = np.flatnonzero((self.regions[sl] == rid) & (self.cells[sl] == FREE))
            self._anchors[rid] = idx
        if len(idx) == 0:
            return r0, r1, c0, c1
        ar, ac = divmod(int(idx[rng.integers(len(idx))]), c1 - c0)
        ar += r0
        ac += c0
        if r1 - r0 > span:
            r0, r1 = max(r0, ar - self.half), min(r1, ar + self.half + 1)
        if c1 - c0 > span:
            c0, c1 = max(c0, ac - self.half), min(c1, ac + self.half + 1)
        return r0, r1, c0, c1

    def _object(self, otype: ObjectType, x0: float, y0: float, w_m: float, h_m: float, room: int | None) -> WorldObject:
        centre = (round(x0 + w_m / 2, 6), round(y0 + h_m / 2, 6))
        return WorldObject(
            id=len(self.objects),
            label=otype.label,
            center_xy=centre,
            size_xy=(round(w_m, 6), round(h_m, 6)),
            room=room,
            solid=otype.solid,
        )

    def _add(self, obj: WorldObject, rid: int) -> WorldObject:
        self.objects.append(obj)
        self.by_region.setdefault(rid, []).append(obj)
        return obj

    # ------------------------------------------------------------------------ connectivity check

    def _try_commit(self, r0: int, c0: int, h: int, w: int) -> bool:
        """Fill the box if the invariant holds (see module docstring); report whether it did."""
        rows, cols = self.cells.shape
        m = self.margin
        R0, R1 = max(r0 - m, 0), min(r0 + h + m, rows)
        C0, C1 = max(c0 - m, 0), min(c0 + w + m, cols)
        mw = self.main[R0:R1, C0:C1]
        rr = np.arange(R0, R1)[:, None]
        cc = np.arange(C0, C1)[None, :]
        dr = np.maximum(np.maximum(r0 - rr, rr - (r0 + h - 1)), 0)
        dc = np.maximum(np.maximum(c0 - cc, cc - (c0 + w - 1)), 0)
        # Same rule as traversable_mask: a cell stays traversable iff clearance >= radius - 1e-9.
        near = np.sqrt(dr * dr + dc * dc) * self.res < ROBOT_RADIUS_M - 1e-9
        removed = mw & near
        if removed.any():
            after = mw & ~near
            if not after.any():
                return False
            lab_b, n_b = ndimage.label(mw, structure=EIGHT_CONNECTED)
            _, n_a = ndimage.label(after, structure=EIGHT_CONNECTED)
            if n_a != n_b:
                return False
            kept = np.bincount(lab_b[after], minlength=n_b + 1)[1:]
            if not (kept > 0).all():
                return False
            if self.room_main is not None and self.room_ids is not None:  # room_main implies room_ids
                ids, counts = np.unique(self.room_ids[R0:R1, C0:C1][removed], return_counts=True)
                sel = ids > 0
                ids, counts = ids[sel], counts[sel]
                if ((self.room_main[ids] - counts) <= 0).any():
                    return False
                self.room_main[ids] -= counts
            self.main[R0:R1, C0:C1] = after
        self.cells[r0 : r0 + h, c0 : c0 + w] = OCCUPIED
        return True

    # -------------------------------------------------------------------------------- placing

    def place(
        self,
        rng: np.random.Generator,
        rid: int,
        otype: ObjectType,
        room: int | None,
        max_tries: int = DEFAULT_MAX_TRIES,
    ) -> WorldObject | None:
        """Place one object of ``otype`` in region ``rid``; None if no accepted spot was found."""
        if otype.solid:
            return self._place_solid(rng, rid, otype, room, max_tries)
        return self._place_on_support(rng, rid, otype, room, max_tries)

    def _place_solid(
        self, rng: np.random.Generator, rid: int, otype: ObjectType, room: int | None, max_tries: int
    ) -> WorldObject | None:
        if rid < 1 or rid > self.n_regions or self.slices[rid - 1] is None:
            return None
        nx, ny = self._cells_of(otype.size_xy_m[0]), self._cells_of(otype.size_xy_m[1])
        shapes = [(ny, nx)] if nx == ny else [(ny, nx), (nx, ny)]  # (rows, cols) per rotation
        wr0, wr1, wc0, wc1 = self._window(rng, rid, self.slices[rid - 1])
        H, W = wr1 - wr0, wc1 - wc0
        ok_region = (self.regions[wr0:wr1, wc0:wc1] == rid) & (self.cells[wr0:wr1, wc0:wc1] == FREE)
        occ = np.zeros((H + 2, W + 2), dtype=bool)
        rows, cols = self.cells.shape
        pr0, pr1, pc0, pc1 = max(wr0 - 1, 0), min(wr1 + 1, rows), max(wc0 - 1, 0), min(wc1 + 1, cols)
        occ[pr0 - (wr0 - 1) : pr1 - (wr0 - 1), pc0 - (wc0 - 1) : pc1 - (wc0 - 1)] = (
            self.cells[pr0:pr1, pc0:pc1] == OCCUPIED
        )
        sat = _integral(ok_region)
        sat_occ = _integral(occ)
        preferred, others, meta = [], [], []
        offset = 0
        for h, w in shapes:
            if h > H or w > W:
                continue
            legal = _box_sums(sat, h, w) == h * w
            if not legal.any():
                continue
            contact = _box_sums(sat_occ, h + 2, w)[:, 1 : W - w + 2] + _box_sums(sat_occ, h, w + 2)[1 : H - h + 2, :]
            flat_legal = legal.ravel()
            against = flat_legal & (contact.ravel() >= min(h, w))
            preferred.append(np.flatnonzero(against) + offset)
            others.append(np.flatnonzero(flat_legal & ~against) + offset)
            meta.append((offset, h, w, W - w + 1))
            offset += flat_legal.size
        if not meta:
            return None
        tries = 0
        for pool in (np.concatenate(preferred), np.concatenate(others)):
            if len(pool) == 0 or tries >= max_tries:
                continue
            k = min(max_tries - tries, len(pool))
            for code in pool[rng.choice(len(pool), size=k, replace=False)]:
                tries += 1
                # the last shape whose code range starts at or below code (meta[0] starts at 0)
                off, h, w, width = next(m for m in reversed(meta) if code >= m[0])
                i, j = divmod(int(code - off), width)
                r0, c0 = wr0 + i, wc0 + j
                if self._try_commit(r0, c0, h, w):
                    ox, oy = self.frame.origin_xy
                    obj = self._object(otype, ox + c0 * self.res, oy + r0 * self.res, w * self.res, h * self.res, room)
                    return self._add(obj, rid)
        return None

    def _place_on_support(
        self, rng: np.random.Generator, rid: int, otype: ObjectType, room: int | None, max_tries: int
    ) -> WorldObject | None:
        supports = [o for o in self.by_region.get(rid, ()) if o.solid and o.label in SUPPORT_LABELS]
        if not supports:
            return None
        placed = [o for o in self.by_region.get(rid, ()) if not o.solid]
        a_m, b_m = self._cells_of(otype.size_xy_m[0]) * self.res, self._cells_of(otype.size_xy_m[1]) * self.res
        for _ in range(max_tries):
            sup = supports[int(rng.integers(len(supports)))]
            sx0, sy0, sx1, sy1 = sup.bounds_xy
            dims = [(a_m, b_m), (b_m, a_m)]
            if rng.random() < 0.5:
                dims.reverse()
            fits = [(w, h) for w, h in dims if w <= sx1 - sx0 + _EPS and h <= sy1 - sy0 + _EPS]
            if not fits:
                continue
            w_m, h_m = fits[0]
            nx = int(math.floor((sx1 - sx0 - w_m) / self.res + _EPS))
            ny = int(math.floor((sy1 - sy0 - h_m) / self.res + _EPS))
            x0 = sx0 + int(rng.integers(nx + 1)) * self.res
            y0 = sy0 + int(rng.integers(ny + 1)) * self.res
            clash = any(
                x0 < q[2] - _EPS and q[0] < x0 + w_m - _EPS and y0 < q[3] - _EPS and q[1] < y0 + h_m - _EPS
                for q in (o.bounds_xy for o in placed)
            )
            if clash:
                continue
            return self._add(self._object(otype, x0, y0, w_m, h_m, sup.room if room is None else room), rid)
        return None

    def fill(
        self,
        rng: np.random.Generator,
        rid: int,
        table_type: str | None,
        n: int,
        table: Sequence[ObjectType],
        room: int | None,
        max_tries: int = DEFAULT_MAX_TRIES,
        single: frozenset[str] = frozenset(),
    ) -> int:
        """Draw and place up to ``n`` objects by weight for ``table_type``; returns how many fit.

        Labels in ``single`` are treated as not ``multiple`` (the generator's fixtures).
        """
        if table_type is None or n <= 0:
            return 0
        present = {o.label for o in self.by_region.get(rid, ())}
        failed: set[str] = set()
        added = 0
        for _ in range(n):
            has_support = any(o.solid and o.label in SUPPORT_LABELS for o in self.by_region.get(rid, ()))
            pool = [
                t
                for t in table
                if t.weight(table_type) > 0
                and t.label not in failed
                and ((t.multiple and t.label not in single) or t.label not in present)
                and (t.solid or has_support)
            ]
            if not pool:
                break
            p = np.array([t.weight(table_type) ** 2 for t in pool], dtype=float)
            otype = pool[int(rng.choice(len(pool), p=p / p.sum()))]
            if self.place(rng, rid, otype, room, max_tries) is None:
                failed.add(otype.label)
            else:
                present.add(otype.label)
                added += 1
        return added

    def finish(self) -> tuple[NDArray[np.uint8], NDArray[np.int32] | None, tuple[WorldObject, ...]]:
        """Turn free cells the robot can no longer reach into OCCUPIED; return cells, room ids, objects."""
        reach = reachable_free(self.cells, self.main, self.res)
        lost = (self.cells == FREE) & ~reach
        if self.reach0 is not None:
            lost &= self.reach0
        self.cells[lost] = OCCUPIED
        if self.room_ids is not None:
            self.room_ids[lost] = 0
        return self.cells, self.room_ids, tuple(self.objects)


def _tile_regions(free: NDArray[np.bool_], tile_cells: int) -> NDArray[np.int32]:
    """Pseudo-regions for maps without rooms: free cells grouped by square tiles of the grid."""
    rows, cols = free.shape
    n_cols = -(-cols // tile_cells)
    r = (np.arange(rows, dtype=np.int32) // tile_cells)[:, None]
    c = (np.arange(cols, dtype=np.int32) // tile_cells)[None, :]
    return np.where(free, r * n_cols + c + 1, 0).astype(np.int32)


def furnish(
    ws: Workspace,
    rng: np.random.Generator,
    objects_per_room: tuple[int, int] = DEFAULT_OBJECTS_PER_ROOM,
    *,
    area_per_object_m2: float = DEFAULT_AREA_PER_OBJECT_M2,
    region_size_m: float = DEFAULT_REGION_SIZE_M,
    max_tries: int = DEFAULT_MAX_TRIES,
    table: Sequence[ObjectType] | None = None,
    keep_clear: NDArray[np.bool_] | None = None,
) -> Workspace:
    """A new workspace with everyday objects added by room type (the input is not changed).

    * Rooms with a type: ``objects_per_room`` (inclusive range) draws per room, by weight for the
      room's table type (:func:`alcon.world.object_table.table_room_type`; balconies get nothing).
    * Rooms of type ``unknown`` (KTH floors) and maps without rooms (UT-AMRL, Willow: the free
      space is cut into ``region_size_m`` square tiles): about one draw per ``area_per_object_m2``
      of free floor (stochastic rounding), as ``living room`` (office-like) objects. Objects in
      maps without rooms get ``room=None``.

    Every placement keeps the ground-truth traversable area one component and every room
    reachable (module docstring); a draw that finds no accepted spot in ``max_tries`` positions is
    skipped. ``keep_clear`` (grid-shaped, or None) marks cells no object may cover, such as the
    route a log's robot drove. New objects get ids after the existing ones; solid ones become
    OCCUPIED in a copy of the grid. ``meta`` gains ``{"furnished": True, "furnish_added": n}``.
    """
    lo, hi = (int(v) for v in objects_per_room)
    if lo < 0 or hi < lo:
        raise AlconError(f"objects_per_room must be 0 <= low <= high, got {objects_per_room!r}")
    if not area_per_object_m2 > 0 or not region_size_m > 0:
        raise AlconError("area_per_object_m2 and region_size_m must be positive")
    if max_tries < 1:
        raise AlconError(f"max_tries must be at least 1, got {max_tries}")
    table = load_object_table() if table is None else tuple(table)
    res = ws.grid.resolution_m
    has_rooms = bool(ws.rooms) and ws.room_ids is not None
    if has_rooms:
        regions = np.asarray(ws.room_ids, dtype=np.int32)
    else:
        regions = _tile_regions(ws.grid.cells == FREE, max(1, int(round(region_size_m / res))))
    if keep_clear is not None:
        regions = np.where(keep_clear, 0, regions).astype(np.int32)
    placer = Placer(ws, regions)
    areas = placer.free_area_m2()
    for rid in range(1, placer.n_regions + 1):
        if areas[rid] <= 0:
            continue
        room_type = ws.room_type(rid) if has_rooms else None
        ttype = table_room_type(room_type)
        if ttype is None:
            continue
        if not has_rooms or room_type == "unknown":
            n = _stochastic_round(areas[rid] / area_per_object_m2, rng)
        else:
            n = int(rng.integers(lo, hi + 1))
        placer.fill(rng, rid, ttype, n, table, rid if has_rooms else None, max_tries)
    cells, room_ids, objects = placer.finish()
    added = len(objects) - placer.n_input
    return replace(
        ws,
        grid=Grid(cells, ws.grid.frame),
        room_ids=room_ids,
        objects=objects,
        meta={**ws.meta, "furnished": True, "furnish_added": added},
    )
