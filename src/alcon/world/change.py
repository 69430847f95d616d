"""A changed world: closed doors, moved furniture and sealed PVPs (SPEC §4.2).

Between the prior's time and now the world changes; :func:`change_world` draws that change.

Doors [ours]
------------
A door is a free passage at most ``door_width_max_m`` (1.2 m) wide between two *regions*. The
regions are the rooms where the workspace has them (``Workspace.room_ids``). Without rooms they
are the *chambers* of the free space: the connected components of the cells whose clearance (the
distance transform of the free space) exceeds ``door_width_max_m / 2`` — the places a disc wider
than a door fits — of at least ``region_min_m2`` each, with every other free cell given to the
chamber geodesically nearest it (a Dijkstra from all chambers at once, its predecessor pointers
followed by pointer doubling). A passage narrower than a door therefore holds no chamber cell and
is split between the chambers it joins where their geodesic zones meet: near its middle, across it.

Either way a passage is a connected piece (8-connected, per pair of regions) of the *contact*:
the free cells of region ``a`` with a free 4-neighbour in region ``b > a``. Its width is the largest
distance between two of its cell centres plus one cell (a straight line of ``n`` cells: ``n``
cells). A piece is a door when it is that narrow, a traversable cell lies on or beside it, and it
cuts the free space locally: within a robot diameter and a cell of it, no 4-path of free cells
leads around it from one side to the other (a fragment of a zone boundary in open space is no
door). Closing a door makes its contact cells OCCUPIED, which seals ``a`` from ``b`` there: every
4-path of free cells from ``a`` to ``b`` steps through a contact cell, and a traversable 8-path has
a free 4-path beside it, since a traversable cell's 8 neighbours are all free (0.18 m > a cell's
diagonal at 0.1 m).

Objects and seals [ours]
------------------------
Movable objects are the solid ones that are not fixtures (:data:`FIXTURE_LABELS`) or kept fixed
by the caller (the targets). A share p of them, drawn uniformly, is removed
(``remove_share`` of them) or moved: vacated, then put at a uniformly drawn position of its region
within ``move_radius_m`` of where it was, on free cells only (so on no other object), off the
``keep_clear`` cells and off every door, rotated by 0 or 90 degrees, and only where it cuts no
traversable area apart (the local window test of :mod:`alcon.world.furnish`); an object with no
such position in ``max_tries`` draws stays where it was.

Each candidate's success region is *sealed* with probability p; when every candidate drew a seal
one drawn uniformly keeps its way. A candidate is sealed by closing the doors of the region it
lies in when the start is elsewhere and that suffices, else by a ring of obstacles around it: the
free cells at distance (``seal_gap_m``, ``seal_gap_m + seal_width_m``] of the success region,
which no 8-path crosses without stepping on (a step changes the distance by at most a cell's
diagonal, less than the ring's width).

The change keeps the episode solvable: objects change first (nothing is cut apart), doors next
(when the drawn doors would cut the start from every candidate not drawn for sealing, they reopen,
last drawn first, until one is reachable), and seals last, each one kept only if a candidate not
sealed is still reachable. Randomness comes only from the passed generator; with p = 0 nothing is
drawn and the workspace itself is returned.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial.distance import pdist

from alcon.errors import AlconError
from alcon.world.geodesic import OFFSETS, GridGraph
from alcon.world.grid import FREE, OCCUPIED, Grid
from alcon.world.traversability import EIGHT_CONNECTED, ROBOT_RADIUS_M, traversable_mask
from alcon.world.workspace import Workspace, WorldObject

FIXTURE_LABELS: frozenset[str] = frozenset({"bathtub", "closet", "kitchen counter", "stairs", "toilet", "wash basin"})
"""Labels of built-in objects, which never move: the fixture classes of the shared plans (data
README §4.1)."""

CONNECTIVITY_MARGIN_M: float = 1.5
"""Margin (m) of the local connectivity window around a moved object's box and clearance ring."""

_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


@dataclass(frozen=True)
class ChangeConfig:
    """How much the world changes between the prior's time and now (SPEC §4.2)."""

    rate: float = 0.0
    """p: the probability that a door closes, the share of movable objects moved or removed and the
    probability that a candidate is sealed off (SPEC default 0: the world of the prior)."""
    door_width_max_m: float = 1.2
    """A free passage at most this wide between two regions is a door (SPEC §4.2)."""
    region_min_m2: float = 2.0
    """Without rooms, the least area of a chamber's wide core [ours]: smaller bulges of a passage
    are not regions of their own."""
    remove_share: float = 0.5
    """Share of the changed objects that are removed rather than moved [ours]."""
    move_radius_m: float = 4.0
    """A moved object's new centre lies within this of its old one (and in its region) [ours]."""
    max_tries: int = 8
    """Positions tried for a moved object before it stays [ours]."""
    seal_gap_m: float = 0.15
    """Distance from a sealed success region to its ring of obstacles [ours]."""
    seal_width_m: float = 0.3
    """Width of the ring of obstacles [ours]; more than a cell's diagonal, so no path steps over it."""
    robot_radius_m: float = ROBOT_RADIUS_M
    """The robot radius of the traversability the change keeps (SPEC §2)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.rate <= 1.0:
            raise AlconError(f"change-rate must be in [0, 1], got {self.rate}")
        if not 0.0 <= self.remove_share <= 1.0:
            raise AlconError(f"remove share must be in [0, 1], got {self.remove_share}")
        if not (self.door_width_max_m > 0 and self.move_radius_m > 0 and self.seal_width_m > 0 and self.seal_gap_m >= 0):
            raise AlconError("door width, move radius and seal width must be > 0, the seal gap >= 0")
        if self.max_tries < 1:
            raise AlconError(f"max tries must be at least 1, got {self.max_tries}")


@dataclass(frozen=True, eq=False)
class Door:
    """A free passage of at most the door width between two regions."""

    cells: NDArray[np.int64]
    """``(n, 2)`` cells that become OCCUPIED when it closes (region ``regions[0]``'s contact)."""
    regions: tuple[int, int]
    """The two regions it joins (room ids, or chamber labels without rooms), the smaller first."""
    width_m: float
    """Its width (m)."""


@dataclass(frozen=True, eq=False)
class MovedObject:
    """One object the change moved or removed."""

    object_id: int
    """Its id in the workspace (ids are kept: a removed object stays in ``objects``, not ``present``)."""
    old_bounds_xy: tuple[float, float, float, float]
    """Its box before (x_min, y_min, x_max, y_max, m)."""
    new_bounds_xy: tuple[float, float, float, float] | None
    """Its box now, or None when it was removed."""


@dataclass(frozen=True, eq=False)
class ChangeRecord:
    """What changed, for the rows and pictures."""

    doors_closed: tuple[Door, ...] = ()
    """The doors that closed (a seal's doors included)."""
    objects: tuple[MovedObject, ...] = ()
    """The objects moved or removed."""
    blocked: tuple[int, ...] = ()
    """Indices of the candidates sealed off."""
    sealed_cells: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    """``(n, 2)`` cells a ring seal made OCCUPIED."""

    @property
    def n_doors_closed(self) -> int:
        return len(self.doors_closed)

    @property
    def n_objects_moved(self) -> int:
        """Objects moved or removed."""
        return len(self.objects)

    @property
    def n_candidates_blocked(self) -> int:
        return len(self.blocked)

    @property
    def closed_cells(self) -> NDArray[np.int64]:
        """``(n, 2)`` cells of the closed doors."""
        parts = [d.cells for d in self.doors_closed]
        return np.concatenate(parts) if parts else np.zeros((0, 2), np.int64)


# ------------------------------------------------------------------------------------ regions


def chamber_regions(grid: Grid, config: ChangeConfig = ChangeConfig()) -> NDArray[np.int32]:
    """Per free cell, its chamber (1..N; 0 off the free space or away from every chamber): the
    regions of a map without rooms (module docstring)."""
    res = grid.resolution_m
    free = grid.free
    clearance_m = ndimage.distance_transform_edt(free) * res
    wide = clearance_m > config.door_width_max_m / 2 + 1e-9
    labels, n = ndimage.label(wide, structure=EIGHT_CONNECTED)
    if n == 0:
        return np.zeros(grid.shape, np.int32)
    counts = np.bincount(labels.ravel(), minlength=n + 1)
    big = counts * res**2 >= config.region_min_m2
    big[0] = False
    relabel = np.zeros(n + 1, np.int32)
    relabel[big] = np.arange(1, int(big.sum()) + 1, dtype=np.int32)
    core = relabel[labels]
    if not core.any():
        return np.zeros(grid.shape, np.int32)
    field_ = GridGraph.build(free, res).field(np.argwhere(core > 0))
    # Each cell's step toward its nearest chamber, as a flat index; pointer doubling finds the chamber cell.
    rows, cols = grid.shape
    pred = field_.predecessor.ravel().astype(np.int64)
    steps = np.array([dr * cols + dc for dr, dc in OFFSETS] + [0], dtype=np.int64)  # index -1 (none): stay
    to = np.arange(rows * cols, dtype=np.int64) + steps[pred]
    while True:
        nxt = to[to]
        if np.array_equal(nxt, to):
            break
        to = nxt
    out = core.ravel()[to].reshape(grid.shape)
    out[~np.isfinite(field_.distance_m)] = 0
    return np.asarray(out, dtype=np.int32)


def workspace_regions(workspace: Workspace, config: ChangeConfig = ChangeConfig()) -> NDArray[np.int32]:
    """The regions doors join and objects move in: room ids where rooms are known, else chambers."""
    if workspace.rooms and workspace.room_ids is not None:
        return np.asarray(workspace.room_ids, dtype=np.int32)
    return chamber_regions(workspace.grid, config)


def find_doors(
    workspace: Workspace, config: ChangeConfig = ChangeConfig(), regions: NDArray[np.int32] | None = None
) -> tuple[Door, ...]:
    """Every door of ``workspace`` (module docstring), in order of their first cell."""
    grid = workspace.grid
    regions = workspace_regions(workspace, config) if regions is None else regions
    free = grid.free
    lab = np.where(free, regions, -1)
    trav = traversable_mask(grid, config.robot_radius_m)
    res = grid.resolution_m
    max_cells = config.door_width_max_m / res + 1e-6
    contacts: dict[tuple[int, int], NDArray[np.bool_]] = {}
    for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        here = lab[max(-dr, 0) : lab.shape[0] - max(dr, 0), max(-dc, 0) : lab.shape[1] - max(dc, 0)]
        there = lab[max(dr, 0) : lab.shape[0] + min(dr, 0) or None, max(dc, 0) : lab.shape[1] + min(dc, 0) or None]
        touch = (here >= 0) & (there >= 0) & (here < there)
        for a, b in set(zip(here[touch].tolist(), there[touch].tolist(), strict=True)):
            mask = contacts.setdefault((a, b), np.zeros(grid.shape, bool))
            sub = mask[max(-dr, 0) : lab.shape[0] - max(dr, 0), max(-dc, 0) : lab.shape[1] - max(dc, 0)]
            sub |= touch & (here == a) & (there == b)
    margin = int(math.ceil(2 * config.robot_radius_m / res)) + 1  # room to walk round a piece's end
    doors: list[Door] = []
    for (a, b), mask in sorted(contacts.items()):
        pieces, n = ndimage.label(mask, structure=EIGHT_CONNECTED)
        for k, sl in enumerate(ndimage.find_objects(pieces), start=1):
            if sl is None:
                continue
            if max(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start) > max_cells:
                continue  # its extent alone is wider than a door
            cells = np.argwhere(pieces[sl] == k) + (sl[0].start, sl[1].start)
            width_m = (float(pdist(cells).max()) if len(cells) > 1 else 0.0) * res + res
            if width_m > config.door_width_max_m + 1e-6:
                continue
            if not _is_cut(free, trav, pieces, k, sl, regions, b, margin):
                continue
            doors.append(Door(cells.astype(np.int64), (int(a), int(b)), round(width_m, 6)))
    doors.sort(key=lambda d: (int(d.cells[0, 0]), int(d.cells[0, 1])))
    return tuple(doors)


# ------------------------------------------------------------------------------------ helpers


def _is_cut(
    free: NDArray[np.bool_], trav: NDArray[np.bool_], pieces: NDArray[np.int32], k: int, sl: tuple[slice, slice],
    regions: NDArray[np.int32], b: int, margin: int,
) -> bool:
    """Whether contact piece ``k`` is a passage: a traversable cell on or beside it, and, in a window
    of ``margin`` cells around it, no 4-path of free cells from its far (``b``) side to its near side
    that avoids it (so a fragment of a zone boundary in open space is no door)."""
    rows, cols = free.shape
    r0, r1 = max(sl[0].start - margin, 0), min(sl[0].stop + margin, rows)
    c0, c1 = max(sl[1].start - margin, 0), min(sl[1].stop + margin, cols)
    piece = pieces[r0:r1, c0:c1] == k
    if not (ndimage.binary_dilation(piece, structure=EIGHT_CONNECTED) & trav[r0:r1, c0:c1]).any():
        return False
    open_ = free[r0:r1, c0:c1] & ~piece
    beside = ndimage.binary_dilation(piece, structure=_FOUR) & open_
    far = beside & (regions[r0:r1, c0:c1] == b)
    near = beside & ~far
    labels, _ = ndimage.label(open_, structure=_FOUR)
    return not np.intersect1d(labels[far], labels[near]).size


def _reaches(
    cells: NDArray[np.uint8], grid: Grid, radius_m: float, start: tuple[int, int], goals: Sequence[NDArray[np.int64]]
) -> list[bool]:
    """Whether the start's traversable 8-component holds a cell of each goal set."""
    trav = traversable_mask(Grid(cells, grid.frame), radius_m)
    if not trav[start]:
        return [False] * len(goals)
    labels, _ = ndimage.label(trav, structure=EIGHT_CONNECTED)
    own = labels[start]
    return [bool(len(g)) and bool((labels[g[:, 0], g[:, 1]] == own).any()) for g in goals]


def _keeps_connected(trav: NDArray[np.bool_], r0: int, c0: int, h: int, w: int, res: float, radius_m: float) -> bool:
    """Whether filling the box keeps the traversable cells connected (the window test of
    :mod:`alcon.world.furnish`); on acceptance ``trav`` is updated in place."""
    reach = int(math.ceil(radius_m / res - 1e-9))
    m = reach + max(1, int(round(CONNECTIVITY_MARGIN_M / res)))
    rows, cols = trav.shape
    R0, R1, C0, C1 = max(r0 - m, 0), min(r0 + h + m, rows), max(c0 - m, 0), min(c0 + w + m, cols)
    before = trav[R0:R1, C0:C1]
    rr, cc = np.arange(R0, R1)[:, None], np.arange(C0, C1)[None, :]
    dr = np.maximum(np.maximum(r0 - rr, rr - (r0 + h - 1)), 0)
    dc = np.maximum(np.maximum(c0 - cc, cc - (c0 + w - 1)), 0)
    near = np.hypot(dr, dc) * res < radius_m - 1e-9
    after = before & ~near
    if (before & near).any():
        lab_b, n_b = ndimage.label(before, structure=EIGHT_CONNECTED)
        _, n_a = ndimage.label(after, structure=EIGHT_CONNECTED)
        if n_a != n_b or not (np.bincount(lab_b[after], minlength=n_b + 1)[1:] > 0).all():
            return False
    trav[R0:R1, C0:C1] = after
    return True


def _object_region(ws: Workspace, obj: WorldObject, cells: NDArray[np.int64], regions: NDArray[np.int32]) -> int:
    """The object's room, or the most common region among the free cells around its box."""
    if ws.rooms and obj.room is not None:
        return int(obj.room)
    if len(cells) == 0:
        return 0
    r0, c0 = np.maximum(cells.min(axis=0) - 1, 0)
    r1, c1 = cells.max(axis=0) + 2
    ring = regions[r0:r1, c0:c1][ws.grid.free[r0:r1, c0:c1]]
    ring = ring[ring > 0]
    return int(np.bincount(ring).argmax()) if len(ring) else 0


def _place(
    ws: Workspace, obj: WorldObject, rid: int, cells: NDArray[np.uint8], ok: NDArray[np.bool_], trav: NDArray[np.bool_],
    config: ChangeConfig, rng: np.random.Generator,
) -> tuple[float, float, float, float] | None:
    """Put the (vacated) object at a drawn legal position of its region; fill its box in ``cells``."""
    frame, res = ws.grid.frame, ws.grid.resolution_m
    sx, sy = obj.size_xy
    nx, ny = max(1, int(round(sx / res))), max(1, int(round(sy / res)))
    centre = frame.world_to_cell(np.asarray(obj.center_xy))
    reach = int(math.ceil(config.move_radius_m / res))
    rows, cols = cells.shape
    wr0, wr1 = max(int(centre[0]) - reach, 0), min(int(centre[0]) + reach + 1, rows)
    wc0, wc1 = max(int(centre[1]) - reach, 0), min(int(centre[1]) + reach + 1, cols)
    window = ok[wr0:wr1, wc0:wc1] & (cells[wr0:wr1, wc0:wc1] == FREE)
    sat = np.zeros((window.shape[0] + 1, window.shape[1] + 1), np.int32)
    sat[1:, 1:] = window.cumsum(0).cumsum(1)
    options: list[tuple[int, int, int, int]] = []  # (row, col, h, w)
    for h, w in {(ny, nx), (nx, ny)}:
        if h > window.shape[0] or w > window.shape[1]:
            continue
        sums = sat[h:, w:] - sat[:-h, w:] - sat[h:, :-w] + sat[:-h, :-w]
        ii, jj = np.nonzero(sums == h * w)
        options.extend((wr0 + int(i), wc0 + int(j), h, w) for i, j in zip(ii, jj, strict=True))
    if not options:
        return None
    for k in rng.choice(len(options), size=min(config.max_tries, len(options)), replace=False):
        r0, c0, h, w = options[int(k)]
        if _keeps_connected(trav, r0, c0, h, w, res, config.robot_radius_m):
            cells[r0 : r0 + h, c0 : c0 + w] = OCCUPIED
            ox, oy = frame.origin_xy
            return (ox + c0 * res, oy + r0 * res, ox + (c0 + w) * res, oy + (r0 + h) * res)
    return None


def _ring(grid: Grid, cells: NDArray[np.uint8], region: NDArray[np.int64], config: ChangeConfig) -> NDArray[np.bool_]:
    """The free cells of the seal ring around ``region`` (module docstring)."""
    inside = np.ones(grid.shape, bool)
    inside[region[:, 0], region[:, 1]] = False
    d_m = ndimage.distance_transform_edt(inside) * grid.resolution_m
    ring: NDArray[np.bool_] = (d_m > config.seal_gap_m) & (d_m <= config.seal_gap_m + config.seal_width_m) & (cells == FREE)
    return ring


# ------------------------------------------------------------------------------------ change


def change_world(
    workspace: Workspace,
    config: ChangeConfig,
    rng: np.random.Generator,
    *,
    start_cell: tuple[int, int] | None = None,
    goals: Sequence[NDArray[np.int64]] = (),
    keep_clear: NDArray[np.bool_] | None = None,
    fixed_objects: Collection[int] = (),
    doors: tuple[Door, ...] | None = None,
    regions: NDArray[np.int32] | None = None,
) -> tuple[Workspace, ChangeRecord]:
    """The world now, and what changed since ``workspace`` (the world of the prior; SPEC §4.2).

    ``goals`` are the candidates' success regions (cells), ``start_cell`` where the robot starts:
    with both, at least one candidate stays reachable from the start and seals are drawn (with two
    or more candidates). ``keep_clear`` marks cells no moved object may cover (the start),
    ``fixed_objects`` ids that never move (the targets). ``doors`` and ``regions`` are
    :func:`find_doors`' and :func:`workspace_regions`' of ``workspace`` when the caller holds them.
    Objects keep their ids; a removed object stays in ``objects``, not ``present`` (it owns no
    cells, so nothing detects it).
    """
    if config.rate == 0.0:
        return workspace, ChangeRecord()
    p = config.rate
    grid = workspace.grid
    regions = workspace_regions(workspace, config) if regions is None else regions
    doors = find_doors(workspace, config, regions) if doors is None else doors
    cells = grid.cells.copy()
    keep = np.zeros(grid.shape, bool) if keep_clear is None else np.asarray(keep_clear, bool)
    solvable = start_cell is not None and len(goals) > 0

    # Seal draws first, so the door step keeps a candidate that stays open.
    sealed = [bool(v) for v in rng.random(len(goals)) < p] if solvable and len(goals) >= 2 else [False] * len(goals)
    if sealed and all(sealed):
        sealed[int(rng.integers(len(sealed)))] = False

    # Objects: vacate every changed one, then put the moved ones back one by one.
    fixed = set(int(i) for i in fixed_objects)
    movable = [o for o in workspace.objects if o.solid and o.label not in FIXTURE_LABELS and o.id not in fixed]
    share = p * len(movable)
    n_change = int(math.floor(share) + (rng.random() < share - math.floor(share)))
    chosen = [movable[int(i)] for i in np.sort(rng.choice(len(movable), size=n_change, replace=False))] if n_change else []
    removing = rng.random(len(chosen)) < config.remove_share
    own_cells = {o.id: workspace.object_cells(o) for o in chosen}
    others = np.zeros(grid.shape, bool)
    for o in workspace.objects:
        if o.solid and o.id not in own_cells:
            oc = workspace.object_cells(o)
            others[oc[:, 0], oc[:, 1]] = True
    for o in chosen:
        oc = own_cells[o.id]
        free_again = ~others[oc[:, 0], oc[:, 1]]
        cells[oc[free_again, 0], oc[free_again, 1]] = FREE
    door_cells = np.zeros(grid.shape, bool)
    for d in doors:
        door_cells[d.cells[:, 0], d.cells[:, 1]] = True
    trav = traversable_mask(Grid(cells, grid.frame), config.robot_radius_m)
    objects = list(workspace.objects)
    moved: list[MovedObject] = []
    for o, remove in zip(chosen, removing, strict=True):
        rid = _object_region(workspace, o, own_cells[o.id], regions)
        new_bounds = None
        if not remove:
            ok = (regions == rid) & ~keep & ~door_cells if rid > 0 else np.zeros(grid.shape, bool)
            new_bounds = _place(workspace, o, rid, cells, ok, trav, config, rng)
            if new_bounds is None:  # nowhere to go: it stays where it was
                oc = own_cells[o.id]
                cells[oc[:, 0], oc[:, 1]] = OCCUPIED
                trav = traversable_mask(Grid(cells, grid.frame), config.robot_radius_m)
                continue
            x0, y0, x1, y1 = new_bounds
            centre = (round((x0 + x1) / 2, 6), round((y0 + y1) / 2, 6))
            objects[o.id] = replace(o, center_xy=centre, size_xy=(round(x1 - x0, 6), round(y1 - y0, 6)))
        else:
            objects[o.id] = replace(o, solid=False, present=False)
        moved.append(MovedObject(o.id, o.bounds_xy, new_bounds))

    # Doors: each closes with probability p unless it touches ``keep_clear``; they reopen, last
    # drawn first, while no candidate left open is reachable.
    shut = rng.random(len(doors)) < p
    closing = [d for d, s in zip(doors, shut, strict=True) if s and not keep[d.cells[:, 0], d.cells[:, 1]].any()]
    for d in closing:
        cells[d.cells[:, 0], d.cells[:, 1]] = OCCUPIED
    open_goals = [g for g, s in zip(goals, sealed, strict=True) if not s]
    if solvable and start_cell is not None:
        while closing and not any(_reaches(cells, grid, config.robot_radius_m, start_cell, open_goals)):
            d = closing.pop()
            cells[d.cells[:, 0], d.cells[:, 1]] = grid.cells[d.cells[:, 0], d.cells[:, 1]]
    closed = list(closing)

    # Seals: the doors of the candidate's region when the start lies elsewhere, else a ring.
    blocked: list[int] = []
    ring_cells = np.zeros(grid.shape, bool)
    if solvable and start_cell is not None:
        for i in np.flatnonzero(sealed):
            goal = goals[int(i)]
            trial = cells.copy()
            room = int(np.bincount(regions[goal[:, 0], goal[:, 1]]).argmax()) if len(goal) else 0
            own_doors = [d for d in doors if room in d.regions and d not in closed]
            shut_doors: list[Door] = []
            if room > 0 and regions[start_cell] != room:
                for d in own_doors:
                    trial[d.cells[:, 0], d.cells[:, 1]] = OCCUPIED
                shut_doors = own_doors
            reach = _reaches(trial, grid, config.robot_radius_m, start_cell, [goal, *open_goals])
            if reach[0]:  # the doors did not suffice: a ring instead
                trial = cells.copy()
                ring = _ring(grid, trial, goal, config)
                trial[ring] = OCCUPIED
                shut_doors = []
                reach = _reaches(trial, grid, config.robot_radius_m, start_cell, [goal, *open_goals])
                if not reach[0] and any(reach[1:]):
                    ring_cells |= ring
            if reach[0] or not any(reach[1:]):
                continue  # cannot seal it without cutting every open candidate off
            cells = trial
            closed.extend(shut_doors)
            blocked.append(int(i))

    new = replace(workspace, grid=Grid(cells, grid.frame), objects=tuple(objects),
                  meta={**workspace.meta, "change_rate": p})
    record = ChangeRecord(tuple(closed), tuple(moved), tuple(blocked), np.argwhere(ring_cells & (cells == OCCUPIED)))
    return new, record


def removed_ids(record: ChangeRecord) -> tuple[int, ...]:
    """Ids of the objects the change removed."""
    return tuple(m.object_id for m in record.objects if m.new_bounds_xy is None)
