"""Seeded procedural office floors: corridors that close loops, rooms off them through doors (SPEC §15).

``generate_building(seed)`` builds the floor ``procedural-building:<seed>`` from
``np.random.default_rng(seed)`` alone, so a seed names the same floor on every machine.

Layout [ours]
-------------
* The floor is a rectangle whose long side (x, outer wall included) is 40-120 m, in a grid with the
  homes' 0.5 m unknown margin and 0.2 m OCCUPIED outer wall (:mod:`alcon.world.generator`).
* 2-3 *long corridors* run along x from outer wall to outer wall. Below the first and above the
  last lies one row of rooms (an edge row); between two neighbouring long corridors lies a band of
  two room rows back to back (a double-loaded corridor plan). Every row is 4-7 m deep.
* Each band is crossed by 2-3 *cross corridors* as wide as the long ones (1.8-2.4 m), at the band's
  ends (flush with the outer wall or a few metres in) and in between, so the corridors form a
  ladder: a band crossed ``c`` times encloses ``c - 1`` loops (``meta["loops"]``).
* The floor holds 20-60 rooms. Its length is drawn so that the mean room width lies in 3-9 m; the
  rooms of a row segment share it at random widths, none narrower than 2.5 m or (where the count
  allows) wider than 12 m. Interior walls are 0.1 or 0.2 m thick, one thickness per floor.
* Every room touches exactly one long corridor and has a door (0.9-1.2 m, at least 0.3 m from a
  corner) in that wall; a room 6 m wide or wider gets a second one with probability 0.5. No door
  joins two rooms, so each room is reached from the corridor through its own doors. Door cells
  belong to the room (0.1 m walls) or half to the room, half to the corridor (0.2 m walls).
* Types: offices, meeting rooms (the larger rooms), kitchens, restrooms and storage (the smaller
  rooms), in the shares of :func:`_room_types`; corridors are rooms of type ``corridor``, after
  the others (long corridors first).

Furniture [ours]
----------------
The object table of the homes (:mod:`alcon.world.object_table`, ProcTHOR / AI2-THOR weights and
sizes) has no office room types. Each office type borrows the weights of one table room type
(:data:`TABLE_TYPE`, the mapping :func:`~alcon.world.object_table.table_room_type` makes too)
restricted to the labels that belong in such a room (:data:`EXTRA_LABELS`: no bathtub in an
office toilet, no bed anywhere). As in the homes, every room first gets its :data:`FIXTURES`, then
a few extras by weight, all through :class:`alcon.world.furnish.Placer`, which keeps the
traversable area one component that reaches every room.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError
from alcon.world.catalog import PROCEDURAL_BUILDING_PREFIX
from alcon.world.furnish import Placer
from alcon.world.generator import MARGIN_CELLS, OUTER_WALL_CELLS
from alcon.world.grid import FREE, OCCUPIED, RESOLUTION_M, UNKNOWN, Grid
from alcon.world.object_table import ObjectType, load_object_table, object_type
from alcon.world.traversability import main_component, traversable_mask
from alcon.world.workspace import Room, Workspace

CORRIDOR = "corridor"
OFFICE_TYPES: tuple[str, ...] = ("office", "meeting room", "kitchen", "restroom", "storage")
"""Room types of a floor besides ``corridor``; ``restroom`` is the shared maps' word for a toilet room."""

TABLE_TYPE: dict[str, str] = {
    "office": "living room",
    "meeting room": "living room",
    "storage": "living room",
    "kitchen": "kitchen",
    "restroom": "bathroom",
    CORRIDOR: "living room",
}
"""Table room type whose weights furnish each office type [ours]."""

FIXTURES: dict[str, tuple[str, ...]] = {
    "office": ("desk", "chair"),
    "meeting room": ("dining table", "chair", "chair", "chair"),  # the table's only large table
    "kitchen": ("kitchen counter", "refrigerator", "dining table"),
    "restroom": ("toilet", "toilet", "wash basin"),
    "storage": ("shelving unit", "shelving unit"),
    CORRIDOR: (),
}
"""Objects every room of a type gets first (skipped only if they cannot fit)."""

EXTRA_LABELS: dict[str, frozenset[str] | None] = {
    "office": frozenset({"arm chair", "chair", "dresser", "floor lamp", "garbage can", "house plant", "shelving unit", "side table"}),
    "meeting room": frozenset({"chair", "garbage can", "house plant", "shelving unit", "side table", "television"}),
    "kitchen": None,
    "restroom": frozenset({"garbage can", "wash basin"}),
    "storage": frozenset({"dresser", "garbage can", "shelving unit"}),
    CORRIDOR: frozenset({"arm chair", "chair", "garbage can", "house plant", "shelving unit", "side table"}),
}
"""Labels an extra object of a type may have (None: all the table type's), drawn by its weights."""

EXTRAS: dict[str, tuple[int, int]] = {
    "office": (1, 3),
    "meeting room": (0, 2),
    "kitchen": (0, 2),
    "restroom": (0, 1),
    "storage": (1, 2),
}
"""Inclusive range of extra objects per room; a corridor draws one per 8 m of length with probability 0.5."""

CORRIDOR_M_PER_EXTRA = 8.0
"""Corridor length (m) per possible extra object."""

_CORNER_CELLS = 3
"""A door keeps 0.3 m of wall to the room's corners."""
CROSS_INSET_M = 6.0
"""A band's end cross corridor is flush with the outer wall (probability 0.5) or leaves room for one
row segment of at most a minimum room width plus this much."""


@dataclass(frozen=True)
class BuildingConfig:
    """Ranges of a procedural office floor (SPEC §15); a range ``(lo, hi)`` is inclusive."""

    rooms: tuple[int, int] = (20, 60)
    """Number of rooms, corridors not counted (SPEC §15: 20-60)."""
    side_m: tuple[float, float] = (40.0, 120.0)
    """Length of the floor's long side, outer wall included (SPEC §15: 40-120 m)."""
    long_corridors: tuple[int, int] = (2, 3)
    """Corridors along the long side; at least 2, so that there is a band for cross corridors."""
    cross_corridors: tuple[int, int] = (2, 3)
    """Cross corridors per band between two long corridors; at least 2, so every band closes a loop."""
    corridor_width_m: tuple[float, float] = (1.8, 2.4)
    """Width of the corridors (one draw per floor)."""
    room_depth_m: tuple[float, float] = (4.0, 7.0)
    """Depth of a room row, from its corridor wall to its back wall (one draw per row)."""
    mean_room_width_m: tuple[float, float] = (3.0, 9.0)
    """Mean room width along the corridor the floor's length is drawn for."""
    min_room_width_m: float = 2.5
    """No room is narrower than this."""
    max_room_width_m: float = 12.0
    """No room is wider than this where the room count allows."""
    door_width_m: tuple[float, float] = (0.9, 1.2)
    """Door opening (one draw per door, whole cells)."""
    second_door_width_m: float = 6.0
    """Rooms at least this wide may get a second door."""
    second_door_probability: float = 0.5
    """Probability that such a room gets one."""
    wall_m: tuple[float, ...] = (0.1, 0.2)
    """Interior wall thicknesses, one drawn per floor."""

    def __post_init__(self) -> None:
        for name in ("rooms", "side_m", "long_corridors", "cross_corridors", "corridor_width_m", "room_depth_m",
                     "mean_room_width_m", "door_width_m"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise AlconError(f"BuildingConfig.{name} must be 0 < low <= high, got {(lo, hi)!r}")
        if self.long_corridors[0] < 2 or self.cross_corridors[0] < 2:
            raise AlconError("BuildingConfig needs at least 2 long corridors and 2 cross corridors per band (the loops)")
        if not 0 < self.min_room_width_m <= self.max_room_width_m:
            raise AlconError("BuildingConfig needs 0 < min_room_width_m <= max_room_width_m")
        door_m = self.door_width_m[1] + 2 * _CORNER_CELLS * RESOLUTION_M
        if door_m > self.min_room_width_m or 2 * door_m > self.second_door_width_m:
            raise AlconError("BuildingConfig: the widest door and its corners must fit the narrowest room, "
                             "and two of them a room wide enough for a second door")
        if not self.wall_m or min(self.wall_m) < RESOLUTION_M:
            raise AlconError(f"BuildingConfig.wall_m needs thicknesses of at least one cell ({RESOLUTION_M} m)")


DEFAULT_BUILDING = BuildingConfig()


@dataclass(frozen=True)
class _Rect:
    """A room or corridor floor in inner cells (inside the outer wall): rows [r0, r1), cols [c0, c1)."""

    r0: int
    r1: int
    c0: int
    c1: int

    @property
    def area(self) -> int:
        return (self.r1 - self.r0) * (self.c1 - self.c0)


@dataclass(frozen=True)
class _Door:
    """An opening of the wall rows [w0, w1) at cols [c0, c1); cells at rows < ``split`` belong to
    ``low`` (room index), the others to ``high``."""

    w0: int
    w1: int
    c0: int
    c1: int
    split: int
    low: int
    high: int


@dataclass(frozen=True)
class _Row:
    """A row of rooms: rows [r0, r1), its long corridor (index) and on which side it lies."""

    r0: int
    r1: int
    corridor: int
    corridor_above: bool
    t: int

    @property
    def door_rows(self) -> tuple[int, int]:
        return (self.r1, self.r1 + self.t) if self.corridor_above else (self.r0 - self.t, self.r0)


def _cells(m: float) -> int:
    return max(1, int(round(m / RESOLUTION_M)))


def _draw_cells(rng: np.random.Generator, span_m: tuple[float, float]) -> int:
    return _cells(float(rng.uniform(span_m[0], span_m[1])))


def _allocate(n: int, lengths: list[int], t: int, min_w: int, max_w: int) -> list[int] | None:
    """Rooms per segment, ``n`` in all, roughly in proportion to length; None if they cannot fit."""
    k_max = [(L + t) // (min_w + t) for L in lengths]
    k_min = [min(max(1, -(-(L + t) // (max_w + t))), k) for L, k in zip(lengths, k_max, strict=True)]
    if min(k_max) < 1 or sum(k_min) > n or sum(k_max) < n:
        return None
    total = sum(lengths)
    ideal = [n * L / total for L in lengths]
    k = [min(max(int(round(x)), lo), hi) for x, lo, hi in zip(ideal, k_min, k_max, strict=True)]
    while sum(k) < n:
        j = max((i for i in range(len(k)) if k[i] < k_max[i]), key=lambda i: ideal[i] - k[i])
        k[j] += 1
    while sum(k) > n:
        j = min((i for i in range(len(k)) if k[i] > k_min[i]), key=lambda i: ideal[i] - k[i])
        k[j] -= 1
    return k


def _widths(rng: np.random.Generator, length: int, k: int, t: int, min_w: int) -> list[int]:
    """``k`` room widths (cells) filling ``length`` with ``k - 1`` walls of ``t`` between them."""
    extra = length - (k - 1) * t - k * min_w
    share = rng.uniform(0.5, 1.5, size=k)
    cum = np.rint(extra * np.cumsum(share) / share.sum()).astype(int)
    return [min_w + int(d) for d in np.diff(np.concatenate([[0], cum]))]


def _crosses(rng: np.random.Generator, c: int, width: int, cw: int, t: int, min_w: int) -> list[int] | None:
    """Left columns of one band's ``c`` cross corridors; None if the band is too short for them."""
    end_max = min_w + t + _cells(CROSS_INSET_M)

    def inset() -> int:
        return 0 if rng.random() < 0.5 else int(rng.integers(min_w + t, end_max + 1))

    left, right = inset(), width - cw - inset()
    spacing = (right - left) / (c - 1)
    if spacing < cw + 2 * t + min_w:
        return None
    xs = [left]
    for j in range(1, c - 1):
        jitter = float(rng.uniform(-0.15, 0.15)) * (spacing - cw - 2 * t - min_w)
        xs.append(int(round(left + j * spacing + jitter)))
    xs.append(right)
    return xs


def _segments(xs: list[int], width: int, cw: int, t: int) -> list[tuple[int, int]]:
    """Room intervals [c0, c1) of a middle row between the cross corridors at ``xs``."""
    out = []
    start = 0
    for x in xs:
        if x > start:
            out.append((start, x - t))
        start = x + cw + t
    if start < width:
        out.append((start, width))
    return out


@dataclass(frozen=True)
class _Plan:
    """A floor before rasterising: its size in cells (outer wall included), wall thickness, the
    rooms with their rows, the corridors (long ones first) and the cross corridors per band."""

    rows: int
    cols: int
    t: int
    rooms: list[_Rect]
    room_rows: list[_Row]
    corridors: list[_Rect]
    crosses: list[int]


def _plan(rng: np.random.Generator, cfg: BuildingConfig) -> _Plan | None:
    """The floor's rectangles: rooms (with their rows) and corridors, in inner cells."""
    n = int(rng.integers(cfg.rooms[0], cfg.rooms[1] + 1))
    t = _cells(float(rng.choice(np.asarray(cfg.wall_m, dtype=float))))
    n_long = int(rng.integers(cfg.long_corridors[0], cfg.long_corridors[1] + 1))
    cw = _draw_cells(rng, cfg.corridor_width_m)
    min_w, max_w = _cells(cfg.min_room_width_m), _cells(cfg.max_room_width_m)
    ow = OUTER_WALL_CELLS
    # Rows bottom to top: edge row, then per long corridor the corridor and (but after the last)
    # the two rows of the next band, then the top edge row.
    rows: list[_Row] = []
    long_rows: list[tuple[int, int]] = []
    r = _draw_cells(rng, cfg.room_depth_m)
    rows.append(_Row(0, r, 0, True, t))
    r += t
    for j in range(n_long):
        long_rows.append((r, r + cw))
        r += cw + t
        if j < n_long - 1:
            for above in (False, True):
                d = _draw_cells(rng, cfg.room_depth_m)
                rows.append(_Row(r, r + d, j + above, above, t))
                r += d + t
    d = _draw_cells(rng, cfg.room_depth_m)
    rows.append(_Row(r, r + d, n_long - 1, False, t))
    height = r + d
    # The long side: the mean room width within its range where the side range allows.
    n_rows = len(rows)
    n_cross = [int(rng.integers(cfg.cross_corridors[0], cfg.cross_corridors[1] + 1)) for _ in range(n_long - 1)]
    lo_m, hi_m = cfg.mean_room_width_m
    cut = 2 * sum(n_cross) * (cw + t)  # each cross corridor cuts both rows of its band
    side = [2 * ow + (n * (_cells(w) + t) + cut) / n_rows for w in (lo_m, hi_m)]
    s_lo = max(_cells(cfg.side_m[0]), height + 2 * ow, int(math.ceil(side[0])))
    s_hi = min(_cells(cfg.side_m[1]), int(math.floor(side[1])))
    if s_lo > s_hi:
        s_lo = s_hi = min(max(_cells(cfg.side_m[0]), height + 2 * ow, int(round(side[0]))), _cells(cfg.side_m[1]))
    width = int(rng.integers(s_lo, s_hi + 1)) - 2 * ow
    # Cross corridors per band, then each row's room intervals.
    crosses: list[list[int]] = []
    for c in n_cross:
        xs = _crosses(rng, c, width, cw, t, min_w)
        if xs is None:
            return None
        crosses.append(xs)
    segs: list[tuple[_Row, int, int]] = []
    for i, row in enumerate(rows):
        if i == 0 or i == n_rows - 1:
            segs.append((row, 0, width))
        else:
            segs += [(row, c0, c1) for c0, c1 in _segments(crosses[(i - 1) // 2], width, cw, t)]
    counts = _allocate(n, [c1 - c0 for _, c0, c1 in segs], t, min_w, max_w)
    if counts is None:
        return None
    rooms: list[_Rect] = []
    room_rows: list[_Row] = []
    for (row, c0, c1), k in zip(segs, counts, strict=True):
        c = c0
        for w in _widths(rng, c1 - c0, k, t, min_w):
            rooms.append(_Rect(row.r0, row.r1, c, c + w))
            room_rows.append(row)
            c += w + t
    corridors = [_Rect(a, b, 0, width) for a, b in long_rows]
    for j, xs in enumerate(crosses):
        lo_r, hi_r = long_rows[j][1], long_rows[j + 1][0]
        corridors += [_Rect(lo_r, hi_r, x, x + cw) for x in xs]
    return _Plan(height + 2 * ow, width + 2 * ow, t, rooms, room_rows, corridors, [len(xs) for xs in crosses])


def _room_types(rects: list[_Rect], rng: np.random.Generator) -> list[str]:
    """A type per room [ours]: about one restroom per 12 rooms (at least 2), storage per 15 (at
    least 1), kitchen per 20 (at least 1), all among the smaller half; a meeting room per 7 (at
    least 2) among the larger third; the rest offices."""
    n = len(rects)
    order = sorted(range(n), key=lambda i: (rects[i].area, i))
    out = ["office"] * n
    free = set(range(n))

    def take(pool: list[int], typ: str, count: int) -> None:
        pool = [i for i in pool if i in free]
        for i in rng.permutation(pool)[:count]:
            out[int(i)] = typ
            free.discard(int(i))

    small = order[: max(1, n // 2)]
    take(small, "restroom", max(2, round(n / 12)))
    take(small, "storage", max(1, round(n / 15)))
    take(order[n - max(1, n // 3) :], "meeting room", max(2, round(n / 7)))
    take(order, "kitchen", max(1, round(n / 20)))
    return out


def _doors(plan: _Plan, rng: np.random.Generator, cfg: BuildingConfig) -> list[_Door]:
    """One door per room in its corridor wall, two in wide rooms (module docstring)."""
    n_rooms = len(plan.rooms)
    second = _cells(cfg.second_door_width_m)
    out = []
    for k, (rect, row) in enumerate(zip(plan.rooms, plan.room_rows, strict=True)):
        w0, w1 = row.door_rows
        corridor = n_rooms + row.corridor  # long corridors come first among the corridors
        spans = [(rect.c0, rect.c1)]
        if rect.c1 - rect.c0 >= second and rng.random() < cfg.second_door_probability:
            mid = (rect.c0 + rect.c1) // 2
            spans = [(rect.c0, mid), (mid, rect.c1)]
        for s0, s1 in spans:
            dw = _draw_cells(rng, cfg.door_width_m)
            start = int(rng.integers(s0 + _CORNER_CELLS, s1 - _CORNER_CELLS - dw + 1))
            room_half = (plan.t + 1) // 2  # the room side gets the whole of a one-cell wall
            if row.corridor_above:
                out.append(_Door(w0, w1, start, start + dw, w0 + room_half, k, corridor))
            else:
                out.append(_Door(w0, w1, start, start + dw, w1 - room_half, corridor, k))
    return out


def _rasterise(plan: _Plan, doors: list[_Door]) -> tuple[NDArray[np.uint8], NDArray[np.int32]]:
    m, ow = MARGIN_CELLS, OUTER_WALL_CELLS
    cells = np.full((plan.rows + 2 * m, plan.cols + 2 * m), UNKNOWN, dtype=np.uint8)
    room_ids = np.zeros(cells.shape, dtype=np.int32)
    cells[m : m + plan.rows, m : m + plan.cols] = OCCUPIED
    o = m + ow  # inner cell (0, 0) in grid cells
    for k, r in enumerate(plan.rooms + plan.corridors, start=1):
        cells[o + r.r0 : o + r.r1, o + r.c0 : o + r.c1] = FREE
        room_ids[o + r.r0 : o + r.r1, o + r.c0 : o + r.c1] = k
    for d in doors:
        cells[o + d.w0 : o + d.w1, o + d.c0 : o + d.c1] = FREE
        room_ids[o + d.w0 : o + d.split, o + d.c0 : o + d.c1] = d.low + 1
        room_ids[o + d.split : o + d.w1, o + d.c0 : o + d.c1] = d.high + 1
    return cells, room_ids


def _extras_table(room_type: str, table: tuple[ObjectType, ...]) -> tuple[ObjectType, ...]:
    labels = EXTRA_LABELS.get(room_type)
    return table if labels is None else tuple(t for t in table if t.label in labels)


def _furnish(ws: Workspace, room_ids: NDArray[np.int32], plan: _Plan, rng: np.random.Generator) -> Workspace:
    """Furnish ``ws`` (whose ``room_ids`` is ``room_ids``): fixtures first, then extras by weight."""
    table = load_object_table()
    placer = Placer(ws, room_ids, clean_all=True)
    for room in ws.rooms:
        for label in FIXTURES[room.type]:
            placer.place(rng, room.id, object_type(label), room.id)
    rects = plan.rooms + plan.corridors
    for room in ws.rooms:
        if room.type == CORRIDOR:
            r = rects[room.id - 1]
            length_m = max(r.r1 - r.r0, r.c1 - r.c0) * RESOLUTION_M
            n = int(rng.binomial(int(length_m // CORRIDOR_M_PER_EXTRA), 0.5))
        else:
            lo, hi = EXTRAS[room.type]
            n = int(rng.integers(lo, hi + 1))
        placer.fill(rng, room.id, TABLE_TYPE[room.type], n, _extras_table(room.type, table), room.id,
                    single=frozenset(FIXTURES[room.type]))
    cells, furnished_ids, objects = placer.finish()
    return Workspace(name=ws.name, grid=Grid(cells, ws.grid.frame), rooms=ws.rooms, room_ids=furnished_ids,
                     objects=objects, source=ws.source, meta=ws.meta)


def generate_building(seed: int, config: BuildingConfig = DEFAULT_BUILDING, *, furnished: bool = True) -> Workspace:
    """The office floor of ``seed`` (name ``procedural-building:<seed>``); see the module docstring.

    ``furnished=False`` gives the bare floor the furniture is placed in (same layout, no objects).
    """
    rng = np.random.default_rng(seed)
    for _ in range(100):
        plan = _plan(rng, config)
        if plan is None:
            continue
        types = _room_types(plan.rooms, rng) + [CORRIDOR] * len(plan.corridors)
        doors = _doors(plan, rng, config)
        cells, room_ids = _rasterise(plan, doors)
        bare = Workspace(
            name=f"{PROCEDURAL_BUILDING_PREFIX}{seed}",
            grid=Grid.from_cells(cells, RESOLUTION_M),
            rooms=tuple(Room(k, typ) for k, typ in enumerate(types, start=1)),
            room_ids=room_ids,
            source=(
                f"alcon procedural office floor, seed {seed}; furniture sizes and room weights from "
                "ProcTHOR / AI2-THOR metadata (Apache-2.0)"
            ),
            meta={
                "generator": "alcon.world.building/1",
                "seed": int(seed),
                "loops": int(sum(c - 1 for c in plan.crosses)),
            },
        )
        main = main_component(traversable_mask(bare.grid))
        if not set(range(1, len(types) + 1)) <= set(np.unique(room_ids[main]).tolist()):
            continue
        return _furnish(bare, room_ids, plan, rng) if furnished else bare
    raise RuntimeError(f"no valid procedural building for seed {seed}")  # not reached in practice
