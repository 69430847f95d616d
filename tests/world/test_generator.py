"""generate_home: seeded procedural homes with rooms, doors, fixtures and furniture."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy import ndimage

from alcon.world.generator import generate_home
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN
from alcon.world.object_table import load_object_table, table_room_type
from alcon.world.traversability import main_component, traversable_mask

TABLE = {t.label: t for t in load_object_table()}
SEEDS = range(100)


@pytest.fixture(scope="module")
def homes():
    t0 = time.perf_counter()
    out = [generate_home(s) for s in SEEDS]
    return out, (time.perf_counter() - t0) / len(SEEDS)


def _same(a, b) -> bool:
    return (
        a.name == b.name
        and a.rooms == b.rooms
        and a.objects == b.objects
        and a.grid.frame == b.grid.frame
        and np.array_equal(a.grid.cells, b.grid.cells)
        and np.array_equal(a.room_ids, b.room_ids)
    )


def test_same_seed_same_home_and_seeds_differ() -> None:
    a, b = generate_home(12345), generate_home(12345)
    assert _same(a, b)
    assert a.name == "procedural:12345" and a.meta["seed"] == 12345
    assert a.grid.cells.dtype == np.uint8 and a.room_ids.dtype == np.int32
    assert a.grid.resolution_m == 0.1 and a.grid.frame.origin_xy == (0.0, 0.0)
    c = generate_home(12346)
    assert not _same(a, c)
    assert a.grid.cells.shape != c.grid.cells.shape or not np.array_equal(a.grid.cells, c.grid.cells)


def test_layout_rules(homes) -> None:
    workspaces, _ = homes
    for ws in workspaces:
        cells = ws.grid.cells
        # 4-9 rooms with ids 1..N; the four basic types are always there.
        assert 4 <= len(ws.rooms) <= 9
        assert [r.id for r in ws.rooms] == list(range(1, len(ws.rooms) + 1))
        types = [r.type for r in ws.rooms]
        for must in ("living room", "kitchen", "bathroom", "bedroom"):
            assert must in types
        # House 8-20 m per side plus the 0.5 m unknown margin on each side: grid 9-21 m.
        w, h = ws.grid.frame.size_m
        assert 9.0 - 1e-9 <= w <= 21.0 + 1e-9 and 9.0 - 1e-9 <= h <= 21.0 + 1e-9
        assert (cells[:5] == UNKNOWN).all() and (cells[-5:] == UNKNOWN).all()
        assert (cells[:, :5] == UNKNOWN).all() and (cells[:, -5:] == UNKNOWN).all()
        # Free never 4-adjacent to unknown.
        free, unk = cells == FREE, cells == UNKNOWN
        assert not (free[1:] & unk[:-1]).any() and not (free[:-1] & unk[1:]).any()
        assert not (free[:, 1:] & unk[:, :-1]).any() and not (free[:, :-1] & unk[:, 1:]).any()
        # Every free cell belongs to a room; walls are room 0; ids only on free cells and solid objects.
        assert (ws.room_ids[free] > 0).all()
        ids = ws.object_id_map()
        on_other = (~free) & (ws.room_ids > 0) & (ids < 0)
        assert not on_other.any()
        assert ws.room_ids.max() == len(ws.rooms)


def test_traversable_area_is_one_component_reaching_every_room(homes) -> None:
    workspaces, _ = homes
    for ws in workspaces:
        main = main_component(traversable_mask(ws.grid))
        reached = set(np.unique(ws.room_ids[main]).tolist()) - {0}
        assert reached == set(range(1, len(ws.rooms) + 1)), ws.name
        # All free space is within 0.3 m of the main component and 4-connected (data README §1.6).
        free = ws.grid.cells == FREE
        assert (ndimage.distance_transform_edt(~main)[free] <= 3.0 + 1e-9).all(), ws.name
        _, n = ndimage.label(free)
        assert n == 1, ws.name


def test_objects_fit_their_rooms(homes) -> None:
    workspaces, _ = homes
    for ws in workspaces:
        cells = ws.grid.cells
        assert [o.id for o in ws.objects] == list(range(len(ws.objects)))
        per_room: dict[int, list[str]] = {}
        for obj in ws.objects:
            assert obj.room is not None
            per_room.setdefault(obj.room, []).append(obj.label)
            t = TABLE[obj.label]
            assert t.weight(table_room_type(ws.room_type(obj.room))) > 0, (ws.name, obj)
            c = ws.object_cells(obj)
            if obj.solid:
                assert (cells[c[:, 0], c[:, 1]] == OCCUPIED).all()
                assert (ws.room_ids[c[:, 0], c[:, 1]] == obj.room).all()
                # The table size rounded to whole 0.1 m cells, possibly turned by 90 degrees.
                want = sorted(max(1, round(v / 0.1)) * 0.1 for v in t.size_xy_m)
                assert np.allclose(sorted(obj.size_xy), want), (obj, t)
        # Fixtures by room type.
        for room in ws.rooms:
            labels = per_room.get(room.id, [])
            if room.type == "bathroom":
                assert {"toilet", "bathtub", "wash basin"} <= set(labels), ws.name
            if room.type == "kitchen":
                assert {"kitchen counter", "refrigerator"} <= set(labels), ws.name
            if room.type == "living room":
                assert "sofa" in labels or "television" in labels, ws.name
            for label in set(labels):
                assert TABLE[label].multiple or labels.count(label) == 1
        # Solid object boxes do not overlap.
        ids = np.zeros(cells.shape, int)
        for obj in ws.objects:
            if obj.solid:
                c = ws.object_cells(obj)
                ids[c[:, 0], c[:, 1]] += 1
        assert ids.max() <= 1


def test_fast(homes) -> None:
    _, mean_s = homes
    assert mean_s < 0.1, f"{mean_s * 1000:.1f} ms per home"
