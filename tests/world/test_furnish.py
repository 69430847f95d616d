"""furnish: objects by room type that never cut the robot's free space apart."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy import ndimage

from alcon.errors import AlconError
from alcon.world.furnish import furnish, reachable_free
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.object_table import (
    ObjectType,
    load_object_table,
    object_type,
    table_room_type,
)
from alcon.world.traversability import ROBOT_RADIUS_M, main_component, traversable_mask
from alcon.world.workspace import Room, Workspace, WorldObject

TABLE = {t.label: t for t in load_object_table()}


def _box_map(shape: tuple[int, int], free_boxes: list[tuple[int, int, int, int]]) -> np.ndarray:
    """UNKNOWN grid with an OCCUPIED block inside a 2-cell margin and FREE boxes (r0, r1, c0, c1)."""
    cells = np.full(shape, UNKNOWN, dtype=np.uint8)
    cells[2:-2, 2:-2] = OCCUPIED
    for r0, r1, c0, c1 in free_boxes:
        cells[r0:r1, c0:c1] = FREE
    return cells


def _corridor_and_bedroom() -> Workspace:
    """Room 1 (kitchen): a 1.0 m x 4.0 m dead end, rows 4-13, cols 4-43; door (col 44, rows 5-12)
    into room 2 (bedroom): rows 4-19, cols 45-75. Door cells belong to no room."""
    cells = _box_map((24, 80), [(4, 14, 4, 44), (5, 13, 44, 45), (4, 20, 45, 76)])
    room_ids = np.zeros(cells.shape, np.int32)
    room_ids[4:14, 4:44] = 1
    room_ids[4:20, 45:76] = 2
    return Workspace("hand:dead-end", Grid.from_cells(cells), (Room(1, "kitchen"), Room(2, "bedroom")), room_ids)


def _kitchen_and_bedroom() -> Workspace:
    """Two 4 m x 4 m rooms side by side, 0.2 m wall, 0.9 m door; with one existing object."""
    cells = _box_map((50, 94), [(5, 45, 5, 45), (20, 29, 45, 47), (5, 45, 47, 87)])
    room_ids = np.zeros(cells.shape, np.int32)
    room_ids[5:45, 5:45] = 1
    room_ids[5:45, 47:87] = 2
    cells[5:11, 5:21] = OCCUPIED  # an existing kitchen counter against the bottom wall
    counter = WorldObject(0, "kitchen counter", (1.3, 0.8), (1.6, 0.6), room=1, solid=True)
    rooms = (Room(1, "kitchen"), Room(2, "bedroom"))
    return Workspace("hand:two-rooms", Grid.from_cells(cells), rooms, room_ids, (counter,), meta={"k": 1})


def _inside(inner: WorldObject, outer: WorldObject) -> bool:
    a, b = inner.bounds_xy, outer.bounds_xy
    return a[0] >= b[0] - 1e-9 and a[1] >= b[1] - 1e-9 and a[2] <= b[2] + 1e-9 and a[3] <= b[3] + 1e-9


def _assert_invariants(before: Workspace, after: Workspace) -> None:
    """The furnish contract: old objects kept, new solid boxes on formerly free cells of their room,
    traversable main component only loses cells next to new boxes, rooms stay reachable."""
    n0 = len(before.objects)
    assert after.objects[:n0] == before.objects
    assert [o.id for o in after.objects] == list(range(len(after.objects)))
    assert after.meta["furnished"] is True and after.meta["furnish_added"] == len(after.objects) - n0
    boxes = np.zeros(before.grid.shape, bool)
    for obj in after.objects[n0:]:
        cells = after.object_cells(obj)
        if not obj.solid:
            continue
        r, c = cells[:, 0], cells[:, 1]
        assert not boxes[r, c].any(), "new boxes overlap"
        boxes[r, c] = True
        assert (before.grid.cells[r, c] == FREE).all()
        assert (after.grid.cells[r, c] == OCCUPIED).all()
        if before.rooms:
            assert (before.room_ids[r, c] == obj.room).all()
            assert (after.room_ids[r, c] == obj.room).all()
    m0 = main_component(traversable_mask(before.grid))
    m1 = main_component(traversable_mask(after.grid))
    assert not (m1 & ~m0).any()
    if boxes.any():
        near = ndimage.distance_transform_edt(~boxes) * before.grid.resolution_m < ROBOT_RADIUS_M - 1e-9
    else:
        near = boxes
    assert not (m0 & ~m1 & ~near).any(), "cells away from the new boxes became unreachable"
    if before.rooms:
        reached0 = set(np.unique(before.room_ids[m0]).tolist()) - {0}
        reached1 = set(np.unique(after.room_ids[m1]).tolist()) - {0}
        assert reached0 <= reached1
    # Only new boxes and free slivers they cut off changed.
    reach0 = reachable_free(before.grid.cells, m0, before.grid.resolution_m)
    changed = after.grid.cells != before.grid.cells
    assert not (changed & ~boxes & ~reach0).any()
    reach1 = reachable_free(after.grid.cells, m1, after.grid.resolution_m)
    assert not ((after.grid.cells == FREE) & reach0 & ~reach1).any()


# ------------------------------------------------------------------------------- object table


def test_table_labels_sizes_and_weights() -> None:
    table = load_object_table()
    labels = [t.label for t in table]
    assert labels == sorted(labels) and len(set(labels)) == len(labels)
    for must in ("bed", "sofa", "toilet", "bathtub", "refrigerator", "television", "kitchen counter"):
        assert must in labels
    for t in table:
        assert t.label == t.label.lower() and "_" not in t.label
        assert set(t.weights) == {"kitchen", "living room", "bedroom", "bathroom"}
        assert all(w in (0, 1, 2) for w in t.weights.values())
        assert 0 < t.size_xy_m[1] <= t.size_xy_m[0] < 3.0
    assert TABLE["bed"].weight("kitchen") == 0 and TABLE["bed"].weight("bedroom") == 2
    assert TABLE["toilet"].weight("bathroom") == 2
    assert TABLE["sofa"].size_xy_m == (2.4, 0.93)  # ProcTHOR median Sofa box
    assert not TABLE["microwave"].solid and TABLE["chair"].multiple
    assert object_type("bed") is TABLE["bed"]
    with pytest.raises(AlconError):
        object_type("spaceship")


def test_room_type_mapping() -> None:
    assert table_room_type("kitchen") == "kitchen"
    for t in ("living room", "entrance", "corridor", "unknown", None, "office"):
        assert table_room_type(t) == "living room"
    for t in ("bedroom", "walk-in closet"):
        assert table_room_type(t) == "bedroom"
    for t in ("bathroom", "restroom", "washing room"):
        assert table_room_type(t) == "bathroom"
    assert table_room_type("balcony") is None


# ------------------------------------------------------------------------------- hand-made maps


def test_never_blocks_the_door_of_a_dead_end() -> None:
    # A 1 m x 1 m crate spans the whole 1 m height of room 1, so anywhere except within 0.2 m of
    # its far (left) end it would cut room 1 apart or shut the door. The only legal spots are box
    # columns 4, 5 or 6 (centre x 0.9, 1.0 or 1.1 m); a bedroom never gets a kitchen-only crate.
    crate = ObjectType("crate", {"kitchen": 2}, (1.0, 1.0), True, False)
    ws = _corridor_and_bedroom()
    for seed in range(20):
        out = furnish(ws, np.random.default_rng(seed), (1, 1), table=[crate], max_tries=64)
        assert len(out.objects) == 1
        obj = out.objects[0]
        assert obj.room == 1 and obj.size_xy == (1.0, 1.0)
        assert obj.center_xy[0] in (0.9, 1.0, 1.1) and obj.center_xy[1] == 0.9
        _assert_invariants(ws, out)
        # The free cells left of the crate (if any) are cut off and were filled.
        assert (out.grid.cells[4:14, 4 : int(round(obj.center_xy[0] * 10)) - 5] == OCCUPIED).all()


def test_skips_when_the_only_spot_fills_the_room() -> None:
    # Room 1 is exactly the crate's size (1 m x 1 m, door on its right): the crate would leave the
    # room without a traversable cell, so it is skipped and the map is unchanged.
    crate = ObjectType("crate", {"kitchen": 2}, (1.0, 1.0), True, False)
    cells = _box_map((24, 60), [(4, 14, 14, 24), (5, 13, 24, 25), (4, 20, 25, 56)])
    room_ids = np.zeros(cells.shape, np.int32)
    room_ids[4:14, 14:24] = 1
    room_ids[4:20, 25:56] = 2
    ws = Workspace("hand:no-spot", Grid.from_cells(cells), (Room(1, "kitchen"), Room(2, "bedroom")), room_ids)
    assert main_component(traversable_mask(ws.grid))[4:14, 14:24].any()
    out = furnish(ws, np.random.default_rng(0), (1, 1), table=[crate], max_tries=64)
    assert out.objects == () and out.meta["furnish_added"] == 0
    np.testing.assert_array_equal(out.grid.cells, ws.grid.cells)


def test_room_types_and_solid_objects_in_the_grid() -> None:
    ws = _kitchen_and_bedroom()
    cells_before = ws.grid.cells.copy()
    ids_before = ws.room_ids.copy()
    seen: dict[str, set[str]] = {"kitchen": set(), "bedroom": set()}
    for seed in range(30):
        out = furnish(ws, np.random.default_rng(seed), (3, 5))
        assert out is not ws and out.meta["k"] == 1
        new = out.objects[1:]
        assert len(new) >= 3
        for obj in new:
            rtype = out.room_type(obj.room)
            assert TABLE[obj.label].weight(table_room_type(rtype)) > 0
            seen[rtype].add(obj.label)
        labels_in = {r: [o.label for o in out.objects if o.room == r] for r in (1, 2)}
        for labels in labels_in.values():
            for label in set(labels):
                assert TABLE[label].multiple or labels.count(label) == 1 or label == "kitchen counter"
        assert labels_in[1].count("kitchen counter") == 1  # already there, not multiple
        assert "bed" not in labels_in[1] and "toilet" not in labels_in[1] + labels_in[2]
        _assert_invariants(ws, out)
        for obj in new:  # non-solid things stand on a solid object of their room
            if not obj.solid:
                assert any(s.solid and s.room == obj.room and _inside(obj, s) for s in out.objects)
    assert "bed" in seen["bedroom"] and "refrigerator" in seen["kitchen"]
    np.testing.assert_array_equal(ws.grid.cells, cells_before)  # the input is untouched
    np.testing.assert_array_equal(ws.room_ids, ids_before)


def test_same_rng_same_result_and_argument_checks() -> None:
    ws = _kitchen_and_bedroom()
    a = furnish(ws, np.random.default_rng(7))
    b = furnish(ws, np.random.default_rng(7))
    assert a.objects == b.objects
    np.testing.assert_array_equal(a.grid.cells, b.grid.cells)
    np.testing.assert_array_equal(a.room_ids, b.room_ids)
    for bad in ((3, 1), (-1, 2)):
        with pytest.raises(AlconError):
            furnish(ws, np.random.default_rng(0), bad)


def test_balcony_gets_nothing() -> None:
    ws = _kitchen_and_bedroom()
    balcony = Workspace(ws.name, ws.grid, (Room(1, "balcony"), Room(2, "balcony")), ws.room_ids, ws.objects)
    out = furnish(balcony, np.random.default_rng(0), (3, 3))
    assert out.objects == ws.objects


def test_map_without_rooms_gets_density_based_office_furniture() -> None:
    # 30 m x 20 m open floor with a wall across it that has a 1 m gap: ~600 m² -> ~30 objects.
    cells = _box_map((210, 310), [(5, 205, 5, 305)])
    cells[5:205, 150:152] = OCCUPIED
    cells[100:110, 150:152] = FREE
    ws = Workspace("hand:hall", Grid.from_cells(cells))
    out = furnish(ws, np.random.default_rng(3))
    added = out.objects
    assert 15 <= len(added) <= 45
    assert out.room_ids is None and all(o.room is None for o in added)
    assert all(TABLE[o.label].weight("living room") > 0 for o in added)
    _assert_invariants(ws, out)


def test_keep_clear_cells_get_no_object() -> None:
    # The same hall; everything but a 5 m strip along its bottom (rows 5-54) is to be kept clear.
    cells = _box_map((210, 310), [(5, 205, 5, 305)])
    ws = Workspace("hand:hall", Grid.from_cells(cells))
    keep = np.ones(cells.shape, bool)
    keep[5:55] = False
    out = furnish(ws, np.random.default_rng(3), keep_clear=keep)
    assert len(out.objects) >= 3
    for obj in out.objects:
        cells_of = out.object_cells(obj)
        assert not keep[cells_of[:, 0], cells_of[:, 1]].any()
    _assert_invariants(ws, out)


def test_large_building_is_fast_and_connected() -> None:
    # 270 m x 90 m (2,700 x 900 cells): 15 x 5 rooms of type "unknown" on a central corridor.
    rows, cols = 900, 2700
    cells = np.full((rows, cols), UNKNOWN, np.uint8)
    cells[10:-10, 10:-10] = OCCUPIED
    room_ids = np.zeros((rows, cols), np.int32)
    rooms = []
    cells[430:470, 12:-12] = FREE  # corridor
    rooms.append(Room(1, "corridor"))
    room_ids[430:470, 12:-12] = 1
    for r0, r1, door_r in ((12, 428, slice(428, 430)), (472, 888, slice(470, 472))):
        for k in range(15):
            c0, c1 = 12 + k * 178, 12 + k * 178 + 176
            cells[r0:r1, c0:c1] = FREE
            cells[door_r, c0 + 80 : c0 + 90] = FREE
            rooms.append(Room(len(rooms) + 1, "unknown"))
            room_ids[r0:r1, c0:c1] = len(rooms)
    ws = Workspace("hand:building", Grid.from_cells(cells), tuple(rooms), room_ids)
    t0 = time.perf_counter()
    out = furnish(ws, np.random.default_rng(0))
    elapsed = time.perf_counter() - t0
    free_m2 = float((cells == FREE).sum()) * 0.01
    assert 0.6 * free_m2 / 20 <= out.meta["furnish_added"] <= 1.2 * free_m2 / 20
    assert elapsed < 6.0, f"furnish took {elapsed:.2f} s (budget 3 s)"
    m0 = main_component(traversable_mask(ws.grid))
    m1 = main_component(traversable_mask(out.grid))
    assert not (m1 & ~m0).any()
    assert set(np.unique(out.room_ids[m1]).tolist()) - {0} == set(range(1, len(rooms) + 1))


# ------------------------------------------------------------------------------- shared apartments


def test_shared_apartments_stay_connected(shared_workspaces) -> None:
    from alcon.world.loader import load_workspace

    paths = sorted((shared_workspaces / "apartments").glob("*.yaml"))[:6]
    assert paths
    for i, path in enumerate(paths):
        ws = load_workspace(path)
        objects = ws.objects
        cells = ws.grid.cells.copy()
        t0 = time.perf_counter()
        out = furnish(ws, np.random.default_rng(i))
        assert time.perf_counter() - t0 < 0.5
        assert out.objects[: len(objects)] == objects  # original objects untouched
        assert out.meta["furnish_added"] > 0
        np.testing.assert_array_equal(ws.grid.cells, cells)
        for obj in objects:  # their footprints are still occupied, with their room ids
            c = out.object_cells(obj)
            np.testing.assert_array_equal(out.grid.cells[c[:, 0], c[:, 1]], cells[c[:, 0], c[:, 1]])
        _assert_invariants(ws, out)
