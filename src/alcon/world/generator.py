"""Seeded procedural homes: rectangular rooms, walls, doors, fixtures and furniture.

``generate_home(seed)`` builds the whole workspace from ``np.random.default_rng(seed)`` alone, so a
seed names the same home on every machine (numpy's PCG64 streams are platform independent).

Layout [ours]
-------------
* The house is a rectangle of 8-20 m per side (outer wall 0.2 m included, about 11-22 m² of
  house per room), in a grid with a 0.5 m unknown margin (so the grid is 9-21 m per side). The
  outer wall is OCCUPIED, so free cells never touch unknown ones.
* It holds 4-9 rooms. With 6 or more rooms, a corridor (1.2-1.5 m wide) often runs along the long
  axis. The floor is then cut by binary space partitioning: the largest room that can be split is
  cut across its longer side at 30-70 % by an interior wall 0.1 or 0.2 m thick (one thickness per
  home), never leaving a room narrower than 2 m.
* Types: living room (the largest room), kitchen, bathroom and bedroom, plus bedrooms, at most one
  restroom and one walk-in closet; the small types take the smallest rooms, the corridor is
  ``corridor``.
* Doors (0.8-1.0 m wide, at least 0.1-0.2 m from a corner) join rooms that share a wall: a
  random spanning tree that prefers the corridor and the living room as hubs and avoids doors
  between two private rooms, plus up to two extra doors from a hub or the kitchen. Door cells
  belong to the rooms on either side of the door line (``room_ids``), walls are room 0.
* Furniture goes in through :class:`alcon.world.furnish.Placer`, the code :func:`furnish` uses:
  first each room's fixtures (:data:`FIXTURES`), then a few extra objects drawn by the room
  type's weights (:data:`EXTRAS`). Every placement keeps the ground-truth traversable area one
  8-connected component that reaches every room; free slivers the robot can no longer reach are
  made OCCUPIED, so all free space is within 0.3 m of that component, as in the shared maps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alcon.world.catalog import PROCEDURAL_PREFIX
from alcon.world.furnish import Placer
from alcon.world.grid import FREE, OCCUPIED, RESOLUTION_M, UNKNOWN, Grid
from alcon.world.object_table import load_object_table, object_type, table_room_type
from alcon.world.traversability import main_component, traversable_mask
from alcon.world.workspace import Room, Workspace

MARGIN_CELLS = 5
"""Unknown margin around the house (0.5 m)."""
OUTER_WALL_CELLS = 2
"""Outer wall thickness (0.2 m)."""
MIN_ROOM_CELLS = 20
"""No room is narrower than 2 m (inside its walls)."""
SIDE_RANGE_M = (8.0, 20.0)
"""House width and height, outer wall included."""

FIXTURES: dict[str, tuple[str, ...]] = {
    "kitchen": ("kitchen counter", "refrigerator"),
    "bathroom": ("bathtub", "toilet", "wash basin"),
    "restroom": ("toilet",),
    "bedroom": ("bed",),
    "living room": ("sofa", "television"),
    "walk-in closet": ("dresser",),
    "corridor": (),
}
"""Objects every room of a type gets first, largest first (skipped only if they cannot fit)."""

EXTRAS: dict[str, tuple[int, int]] = {
    "living room": (1, 3),
    "kitchen": (0, 2),
    "bedroom": (1, 2),
    "bathroom": (0, 1),
    "restroom": (0, 0),
    "walk-in closet": (0, 1),
    "corridor": (0, 2),
}
"""Inclusive range of extra objects drawn by weight after the fixtures."""

_HUBS = frozenset({"corridor", "living room"})
_PRIVATE = frozenset({"bedroom", "bathroom", "restroom", "walk-in closet"})
_SMALL = ("bathroom", "restroom", "walk-in closet")


@dataclass(frozen=True)
class _Rect:
    """Room floor in house cells: rows [r0, r1), cols [c0, c1)."""

    r0: int
    r1: int
    c0: int
    c1: int

    @property
    def h(self) -> int:
        return self.r1 - self.r0

    @property
    def w(self) -> int:
        return self.c1 - self.c0

    @property
    def area(self) -> int:
        return self.h * self.w


def _split(rect: _Rect, rng: np.random.Generator, t: int) -> tuple[_Rect, _Rect] | None:
    """Cut ``rect`` by a wall of ``t`` cells across its longer side, or None if too small."""
    can_rows = rect.h >= 2 * MIN_ROOM_CELLS + t
    can_cols = rect.w >= 2 * MIN_ROOM_CELLS + t
    if not (can_rows or can_cols):
        return None
    if can_rows and can_cols:
        ratio = rect.h / rect.w
        cut_rows = ratio > 1.25 or (ratio >= 0.8 and rng.random() < 0.5)
    else:
        cut_rows = can_rows
    length = rect.h if cut_rows else rect.w
    p = int(round(length * rng.uniform(0.3, 0.7) - t / 2))
    p = min(max(p, MIN_ROOM_CELLS), length - MIN_ROOM_CELLS - t)
    if cut_rows:
        return _Rect(rect.r0, rect.r0 + p, rect.c0, rect.c1), _Rect(rect.r0 + p + t, rect.r1, rect.c0, rect.c1)
    return _Rect(rect.r0, rect.r1, rect.c0, rect.c0 + p), _Rect(rect.r0, rect.r1, rect.c0 + p + t, rect.c1)


def _floor_plan(rng: np.random.Generator) -> tuple[int, int, int, list[_Rect], _Rect | None] | None:
    """House size (rows, cols), wall thickness, room rectangles and the corridor (or None)."""
    n_rooms = int(rng.integers(4, 10))
    t = int(rng.integers(1, 3))
    area = n_rooms * rng.uniform(11.0, 22.0)
    aspect = math.exp(rng.uniform(-0.5, 0.5))
    lo, hi = SIDE_RANGE_M
    w_m = min(max(math.sqrt(area * aspect), lo), hi)
    h_m = min(max(area / w_m, lo), hi)
    cols, rows = int(round(w_m / RESOLUTION_M)), int(round(h_m / RESOLUTION_M))
    ow = OUTER_WALL_CELLS
    inner = _Rect(ow, rows - ow, ow, cols - ow)
    rects: list[_Rect] = [inner]
    corridor = None
    if n_rooms >= 6 and rng.random() < 0.6:
        cw = int(rng.integers(12, 16))
        along_cols = inner.w >= inner.h  # corridor runs along the long axis
        short = inner.h if along_cols else inner.w
        p = int(round(short * rng.uniform(0.35, 0.65) - cw / 2))
        p = min(max(p, MIN_ROOM_CELLS + t), short - MIN_ROOM_CELLS - t - cw)
        if p >= MIN_ROOM_CELLS + t:
            if along_cols:
                a = _Rect(inner.r0, inner.r0 + p - t, inner.c0, inner.c1)
                corridor = _Rect(inner.r0 + p, inner.r0 + p + cw, inner.c0, inner.c1)
                b = _Rect(inner.r0 + p + cw + t, inner.r1, inner.c0, inner.c1)
            else:
                a = _Rect(inner.r0, inner.r1, inner.c0, inner.c0 + p - t)
                corridor = _Rect(inner.r0, inner.r1, inner.c0 + p, inner.c0 + p + cw)
                b = _Rect(inner.r0, inner.r1, inner.c0 + p + cw + t, inner.c1)
            rects = [a, b]
    target = n_rooms - (corridor is not None)
    while len(rects) < target:
        for k in sorted(range(len(rects)), key=lambda i: -rects[i].area):
            parts = _split(rects[k], rng, t)
            if parts is not None:
                rects[k : k + 1] = list(parts)
                break
        else:
            break
    if len(rects) < 4:  # living room, kitchen, bathroom and a bedroom at least
        return None
    return rows, cols, t, rects, corridor


def _room_types(rects: list[_Rect], rng: np.random.Generator) -> list[str]:
    """A type per rectangle: small types on the smallest rooms, the living room on the largest."""
    k = len(rects)
    types = ["bathroom"]
    extras: list[str] = []
    for _ in range(k - 4):
        pick = str(rng.choice(["bedroom", "restroom", "walk-in closet"], p=[0.6, 0.25, 0.15]))
        extras.append("bedroom" if pick in extras and pick != "bedroom" else pick)
    types += [e for e in extras if e in _SMALL]
    middle = ["kitchen", "bedroom"] + [e for e in extras if e not in _SMALL]
    order = sorted(range(k), key=lambda i: (rects[i].area, i))  # smallest first
    out = [""] * k
    for i, typ in zip(order, types, strict=False):  # types covers only the smallest rooms
        out[i] = typ
    out[order[-1]] = "living room"
    rest = order[len(types) : k - 1]
    for i, typ in zip(rest, [middle[j] for j in rng.permutation(len(middle))], strict=False):
        out[i] = typ
    return out


def _shared_walls(rects: list[_Rect], t: int) -> list[tuple[int, int, bool, int, int, int, int]]:
    """(a, b, vertical, wall start, wall stop, overlap start, overlap stop) for touching rooms."""
    out = []
    for a, ra in enumerate(rects):
        for b, rb in enumerate(rects):
            if a == b:
                continue
            if ra.c1 + t == rb.c0:  # a left of b: a vertical wall at cols [ra.c1, rb.c0)
                lo, hi = max(ra.r0, rb.r0), min(ra.r1, rb.r1)
                if hi > lo:
                    out.append((a, b, True, ra.c1, rb.c0, lo, hi))
            if ra.r1 + t == rb.r0:  # a below b: a horizontal wall at rows [ra.r1, rb.r0)
                lo, hi = max(ra.c0, rb.c0), min(ra.c1, rb.c1)
                if hi > lo:
                    out.append((a, b, False, ra.r1, rb.r0, lo, hi))
    return out


def _doors(
    walls: list[tuple[int, int, bool, int, int, int, int]], types: list[str], rng: np.random.Generator
) -> list[tuple[int, int, bool, int, int, int, int]] | None:
    """Door openings (same tuple, overlap replaced by the opening): spanning tree plus extras."""
    candidates = []
    for wall in walls:
        a, b, _, _, _, lo, hi = wall
        length = hi - lo
        width = int(rng.integers(8, 11))
        corner = 2
        if length < width + 2 * corner:
            width, corner = 8, 1
        if length < width + 2 * corner:
            continue
        start = int(rng.integers(lo + corner, hi - corner - width + 1))
        ta, tb = types[a], types[b]
        cost = rng.random()
        if ta in _HUBS or tb in _HUBS:
            cost -= 1.0 if "corridor" in (ta, tb) else 0.5
        elif ta in _PRIVATE and tb in _PRIVATE:
            cost += 0.5 if "walk-in closet" in (ta, tb) and "bedroom" in (ta, tb) else 1.5
        elif "kitchen" in (ta, tb):
            cost += 0.5
        candidates.append((cost, wall[:5] + (start, start + width)))
    candidates.sort(key=lambda c: c[0])
    parent = list(range(len(types)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    tree, spare = [], []
    for _, door in candidates:
        ra, rb = find(door[0]), find(door[1])
        if ra != rb:
            parent[ra] = rb
            tree.append(door)
        else:
            spare.append(door)
    if len({find(i) for i in range(len(types))}) != 1:
        return None
    spare = [d for d in spare if types[d[0]] in _HUBS | {"kitchen"} or types[d[1]] in _HUBS | {"kitchen"}]
    n_extra = min(int(rng.integers(0, 3)), len(spare))
    extra = [spare[i] for i in sorted(rng.choice(len(spare), size=n_extra, replace=False))] if n_extra else []
    return tree + extra


def _rasterise(
    rows: int, cols: int, rects: list[_Rect], doors: list[tuple[int, int, bool, int, int, int, int]]
) -> tuple[NDArray[np.uint8], NDArray[np.int32]]:
    m = MARGIN_CELLS
    cells = np.full((rows + 2 * m, cols + 2 * m), UNKNOWN, dtype=np.uint8)
    room_ids = np.zeros(cells.shape, dtype=np.int32)
    cells[m : m + rows, m : m + cols] = OCCUPIED
    for k, r in enumerate(rects, start=1):
        cells[m + r.r0 : m + r.r1, m + r.c0 : m + r.c1] = FREE
        room_ids[m + r.r0 : m + r.r1, m + r.c0 : m + r.c1] = k
    for a, b, vertical, w0, w1, s0, s1 in doors:
        mid = w0 + (w1 - w0 + 1) // 2  # the first half of the door line belongs to room a
        if vertical:
            cells[m + s0 : m + s1, m + w0 : m + w1] = FREE
            room_ids[m + s0 : m + s1, m + w0 : m + mid] = a + 1
            room_ids[m + s0 : m + s1, m + mid : m + w1] = b + 1
        else:
            cells[m + w0 : m + w1, m + s0 : m + s1] = FREE
            room_ids[m + w0 : m + mid, m + s0 : m + s1] = a + 1
            room_ids[m + mid : m + w1, m + s0 : m + s1] = b + 1
    return cells, room_ids


def _furnish_home(ws: Workspace, room_ids: NDArray[np.int32], rng: np.random.Generator) -> Workspace:
    """Furnish ``ws``, whose ``room_ids`` is ``room_ids`` (passed apart: the field is optional)."""
    table = load_object_table()
    placer = Placer(ws, room_ids, clean_all=True)
    for room in ws.rooms:
        for label in FIXTURES.get(room.type, ()):
            placer.place(rng, room.id, object_type(label), room.id)
    for room in ws.rooms:
        lo, hi = EXTRAS.get(room.type, (0, 1))
        n = int(rng.integers(lo, hi + 1))
        fixtures = frozenset(FIXTURES.get(room.type, ()))
        placer.fill(rng, room.id, table_room_type(room.type), n, table, room.id, single=fixtures)
    cells, furnished_ids, objects = placer.finish()
    return Workspace(
        name=ws.name,
        grid=Grid(cells, ws.grid.frame),
        rooms=ws.rooms,
        room_ids=furnished_ids,
        objects=objects,
        source=ws.source,
        meta=ws.meta,
    )


def _is_valid(ws: Workspace, room_ids: NDArray[np.int32]) -> bool:
    """Whether the traversable main component of ``ws`` reaches each room of ``room_ids``."""
    main = main_component(traversable_mask(ws.grid))
    reached = np.unique(room_ids[main])
    return set(range(1, len(ws.rooms) + 1)) <= set(reached.tolist())


def generate_home(seed: int) -> Workspace:
    """The procedural home of ``seed`` (name ``procedural:<seed>``); see the module docstring."""
    rng = np.random.default_rng(seed)
    for _ in range(100):
        plan = _floor_plan(rng)
        if plan is None:
            continue
        rows, cols, t, rects, corridor = plan
        types = _room_types(rects, rng)
        if corridor is not None:
            rects, types = rects + [corridor], types + ["corridor"]
        doors = _doors(_shared_walls(rects, t), types, rng)
        if doors is None:
            continue
        cells, room_ids = _rasterise(rows, cols, rects, doors)
        bare = Workspace(
            name=f"{PROCEDURAL_PREFIX}{seed}",
            grid=Grid.from_cells(cells, RESOLUTION_M),
            rooms=tuple(Room(k, typ) for k, typ in enumerate(types, start=1)),
            room_ids=room_ids,
            source=(
                f"alcon procedural home, seed {seed}; furniture sizes and room weights from "
                "ProcTHOR / AI2-THOR metadata (Apache-2.0)"
            ),
            meta={"generator": "alcon.world.generator/1", "seed": int(seed)},
        )
        if not _is_valid(bare, room_ids):
            continue
        return _furnish_home(bare, room_ids, rng)
    raise RuntimeError(f"no valid procedural home for seed {seed}")  # not reached in practice
