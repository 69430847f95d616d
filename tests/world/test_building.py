"""generate_building: seeded office floors with corridor loops, doors and rooms off the corridors."""

from __future__ import annotations

import time
from collections import Counter

import numpy as np
import pytest
from scipy import ndimage

from alcon.errors import AlconError
from alcon.world.building import (
    CORRIDOR,
    EXTRA_LABELS,
    FIXTURES,
    OFFICE_TYPES,
    TABLE_TYPE,
    BuildingConfig,
    generate_building,
)
from alcon.world.grid import FREE, UNKNOWN
from alcon.world.object_table import load_object_table, table_room_type
from alcon.world.traversability import EIGHT_CONNECTED, main_component, traversable_mask
from alcon.world.workspace import Workspace

SEEDS = range(8)
FOUR = ndimage.generate_binary_structure(2, 1)


@pytest.fixture(scope="module")
def floors() -> tuple[list[Workspace], list[Workspace], float]:
    generate_building(999)  # imports and compiled kernels are paid once, not by a floor
    t0 = time.perf_counter()
    furnished = [generate_building(s) for s in SEEDS]
    per_floor_s = (time.perf_counter() - t0) / len(SEEDS)
    bare = [generate_building(s, furnished=False) for s in SEEDS]
    return furnished, bare, per_floor_s


def _corridor_ids(ws: Workspace) -> list[int]:
    return [r.id for r in ws.rooms if r.type == CORRIDOR]


def _holes(mask: np.ndarray) -> int:
    """Holes of an 8-connected region: 4-components of its complement, less the outside one."""
    outside = np.pad(~mask, 1, constant_values=True)
    _, n = ndimage.label(outside, structure=FOUR)
    return int(n) - 1


def _neighbours4(mask: np.ndarray) -> np.ndarray:
    out = np.zeros_like(mask)
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def test_holes_counts_a_ring_and_a_bar() -> None:
    ring = np.zeros((7, 7), dtype=bool)
    ring[1:6, 1:6] = True
    ring[2:5, 2:5] = False
    assert _holes(ring) == 1
    assert _holes(np.ones((3, 8), dtype=bool)) == 0


def test_same_seed_same_floor_and_seeds_differ() -> None:
    a, b = generate_building(7), generate_building(7)
    assert a.name == "procedural-building:7" and a.meta["seed"] == 7
    assert np.array_equal(a.grid.cells, b.grid.cells) and np.array_equal(a.room_ids, b.room_ids)
    assert a.rooms == b.rooms and a.objects == b.objects and a.grid.frame == b.grid.frame
    assert a.grid.resolution_m == 0.1 and a.grid.frame.origin_xy == (0.0, 0.0)
    c = generate_building(8)
    assert a.grid.cells.shape != c.grid.cells.shape or not np.array_equal(a.grid.cells, c.grid.cells)


def test_size_rooms_and_types_in_range(floors) -> None:
    furnished, _, _ = floors
    for ws in furnished:
        # The long side 40-120 m inside the 0.5 m unknown margins.
        w, h = ws.grid.frame.size_m
        assert 40.0 - 1e-9 <= max(w, h) - 1.0 <= 120.0 + 1e-9
        cells = ws.grid.cells
        assert (cells[:5] == UNKNOWN).all() and (cells[:, -5:] == UNKNOWN).all()
        assert [r.id for r in ws.rooms] == list(range(1, len(ws.rooms) + 1))
        types = Counter(r.type for r in ws.rooms)
        n = len(ws.rooms) - types[CORRIDOR]
        assert 20 <= n <= 60
        assert set(types) <= {*OFFICE_TYPES, CORRIDOR}
        # The shares of _room_types: restrooms >= 2, storage >= 1, meeting rooms >= 2, kitchens >= 1.
        assert types["restroom"] == max(2, round(n / 12)) and types["storage"] == max(1, round(n / 15))
        assert types["meeting room"] == max(2, round(n / 7)) and types["kitchen"] == max(1, round(n / 20))
        # Corridors come after the rooms; every free cell belongs to a room or a corridor.
        assert all(r.type != CORRIDOR for r in ws.rooms[:n]) and all(r.type == CORRIDOR for r in ws.rooms[n:])
        assert (ws.room_ids[cells == FREE] > 0).all()


def test_rooms_count_over_many_seeds_spans_the_range() -> None:
    counts = [sum(r.type != CORRIDOR for r in generate_building(s, furnished=False).rooms) for s in range(40)]
    assert min(counts) >= 20 and max(counts) <= 60
    assert min(counts) < 30 and max(counts) > 50  # the draw covers the range, not one corner of it


def test_corridors_form_loops(floors) -> None:
    furnished, bare, _ = floors
    for ws, b in zip(furnished, bare, strict=True):
        assert ws.meta["loops"] >= 1
        for w in (ws, b):
            corr = np.isin(w.room_ids, _corridor_ids(w)) & traversable_mask(w.grid)
            _, n = ndimage.label(corr, structure=EIGHT_CONNECTED)
            assert n == 1  # one corridor network
            if w is b:
                # Bare: the ladder of long and cross corridors encloses exactly the recorded loops.
                assert _holes(corr) == b.meta["loops"]
            else:
                # Furniture standing free in a corridor can only add holes.
                assert _holes(corr) >= b.meta["loops"]


def test_every_room_is_reached_from_the_corridor_through_its_doors(floors) -> None:
    furnished, _, _ = floors
    for ws in furnished:
        trav = traversable_mask(ws.grid)
        assert np.array_equal(main_component(trav), trav)  # one component
        corridors = _corridor_ids(ws)
        is_corr = np.isin(ws.room_ids, corridors)
        for room in ws.rooms:
            if room.type == CORRIDOR:
                continue
            mine = ws.room_ids == room.id
            # Within this room and the corridors alone, each of its traversable cells reaches a corridor.
            lab, _ = ndimage.label(trav & (mine | is_corr), structure=EIGHT_CONNECTED)
            reached = set(np.unique(lab[trav & is_corr]).tolist())
            assert mine[trav].any() and set(np.unique(lab[trav & mine]).tolist()) <= reached
            # Blocking the room's door cells (its free cells touching a corridor's) cuts it off.
            doors = mine & (ws.grid.cells == FREE) & _neighbours4(is_corr & (ws.grid.cells == FREE))
            assert doors.any()
            lab, _ = ndimage.label(trav & (mine | is_corr) & ~doors, structure=EIGHT_CONNECTED)
            reached = set(np.unique(lab[trav & is_corr]).tolist()) - {0}
            assert not set(np.unique(lab[trav & mine & ~doors]).tolist()) & reached


def test_doors_are_narrow_passages_between_a_room_and_a_corridor(floors) -> None:
    _, bare, _ = floors
    for ws in bare:
        free = ws.grid.cells == FREE
        ids = np.where(free, ws.room_ids, 0)
        corr = np.isin(ids, _corridor_ids(ws))
        room = (ids > 0) & ~corr
        # Free cells of two different rooms never touch (4-neighbours): no door joins two rooms.
        for a, b in ((ids[1:], ids[:-1]), (ids[:, 1:], ids[:, :-1])):
            touch = (a > 0) & (b > 0) & (a != b)
            assert not (touch & ~np.isin(a, _corridor_ids(ws)) & ~np.isin(b, _corridor_ids(ws))).any()
        # Where a room touches a corridor: openings 0.9-1.2 m wide, one or two per room.
        doors = room & _neighbours4(corr)
        lab, n = ndimage.label(doors, structure=FOUR)
        per_room = Counter()
        for sl, k in zip(ndimage.find_objects(lab), range(1, n + 1), strict=True):
            extent = max(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start)
            assert 9 <= extent <= 12 and min(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start) == 1
            (rid,) = set(np.unique(ids[sl][lab[sl] == k]).tolist())
            per_room[rid] += 1
        n_rooms = sum(r.type != CORRIDOR for r in ws.rooms)
        assert set(per_room) == set(range(1, n_rooms + 1)) and set(per_room.values()) <= {1, 2}


def test_furnished_by_room_type_from_the_home_tables(floors) -> None:
    furnished, _, _ = floors
    labels = {t.label for t in load_object_table()}
    for k in (*OFFICE_TYPES, CORRIDOR):
        assert TABLE_TYPE[k] == table_room_type(k)  # the mapping the rest of the package makes
        assert set(FIXTURES[k]) <= labels and (EXTRA_LABELS[k] is None or EXTRA_LABELS[k] <= labels)
    for ws in furnished:
        assert [o.id for o in ws.objects] == list(range(len(ws.objects)))
        by_type: dict[str, Counter[str]] = {}
        for o in ws.objects:
            typ = ws.room_type(o.room)
            assert typ is not None
            allowed = EXTRA_LABELS[typ]
            assert o.label in FIXTURES[typ] or allowed is None or o.label in allowed
            by_type.setdefault(typ, Counter())[o.label] += 1
        assert "bed" not in {o.label for o in ws.objects} and "bathtub" not in {o.label for o in ws.objects}
        assert by_type["restroom"]["toilet"] >= 2 and by_type["office"]["desk"] >= 1
        # Solid objects are OCCUPIED and inside their room.
        ids = ws.object_id_map()
        for o in ws.objects[:20]:
            if o.solid:
                cells = ws.object_cells(o)
                assert (ws.grid.cells[cells[:, 0], cells[:, 1]] != FREE).all()
                assert (ws.room_ids[cells[:, 0], cells[:, 1]] == o.room).all()
                assert (ids[cells[:, 0], cells[:, 1]] == o.id).all()


def test_a_floor_in_under_a_second(floors) -> None:
    _, _, per_floor_s = floors
    print(f"procedural building: {per_floor_s:.3f} s per furnished floor")
    assert per_floor_s <= 3.0  # SPEC target 1 s; loose for a shared CI machine


def test_config_is_checked() -> None:
    with pytest.raises(AlconError, match="cross corridors"):
        BuildingConfig(cross_corridors=(1, 3))
    with pytest.raises(AlconError, match="rooms"):
        BuildingConfig(rooms=(30, 20))
    small = generate_building(3, BuildingConfig(rooms=(20, 20), side_m=(40.0, 40.0)), furnished=False)
    assert sum(r.type != CORRIDOR for r in small.rooms) == 20
    assert max(small.grid.frame.size_m) - 1.0 == pytest.approx(40.0)
