"""The changed world (SPEC §4.2): doors, moved objects, sealed PVPs, and p = 0 as a no-op."""

from __future__ import annotations

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.world.change import ChangeConfig, chamber_regions, change_world, find_doors, removed_ids
from alcon.world.geodesic import GridGraph
from alcon.world.grid import FREE, OCCUPIED, Grid
from alcon.world.traversability import traversable_mask
from alcon.world.workspace import Room, Workspace, WorldObject


def _two_rooms() -> Workspace:
    """4 m x 6 m, a 0.2 m wall at columns 30-31 with a 0.8 m door (rows 5-12) and a 2 m opening
    (rows 20-39); room 1 is columns <= 30, room 2 columns >= 31."""
    cells = np.full((42, 62), OCCUPIED, np.uint8)
    cells[1:41, 1:61] = FREE
    cells[1:41, 30:32] = OCCUPIED
    cells[5:13, 30:32] = FREE
    cells[20:40, 30:32] = FREE
    rooms = np.zeros(cells.shape, np.int32)
    rooms[:, :31] = 1
    rooms[:, 31:] = 2
    rooms[cells != FREE] = 0
    return Workspace("two-rooms", Grid.from_cells(cells), (Room(1, "bedroom"), Room(2, "kitchen")), rooms)


def _corridor() -> Workspace:
    """Two 4 m halls joined by a 3 m corridor 0.8 m wide (rows 17-24); no rooms."""
    cells = np.full((42, 112), OCCUPIED, np.uint8)
    cells[1:41, 1:41] = FREE
    cells[1:41, 71:111] = FREE
    cells[17:25, 41:71] = FREE
    return Workspace("corridor", Grid.from_cells(cells))


def _reachable(ws: Workspace, start: tuple[int, int], goal: np.ndarray) -> bool:
    trav = traversable_mask(ws.grid)
    field = GridGraph.build(trav, ws.grid.resolution_m).field([start])
    return bool(np.isfinite(field.at(goal)).any())


def test_door_between_rooms_is_found_and_a_wide_opening_is_not() -> None:
    doors = find_doors(_two_rooms())
    assert len(doors) == 1
    (door,) = doors
    assert door.regions == (1, 2)
    assert door.width_m == pytest.approx(0.8)
    # Room 1's side of the contact: column 30, rows 5-12.
    assert sorted(map(tuple, door.cells.tolist())) == [(r, 30) for r in range(5, 13)]


def test_closing_the_door_seals_it_locally() -> None:
    ws = _two_rooms()
    (door,) = find_doors(ws)
    cells = ws.grid.cells.copy()
    cells[20:40, 30:32] = OCCUPIED  # wall up the wide opening: the door is the only way
    cells[door.cells[:, 0], door.cells[:, 1]] = OCCUPIED
    trav = traversable_mask(Grid(cells, ws.grid.frame))
    field = GridGraph.build(trav, 0.1).field([(10, 10)])
    assert np.isinf(field.distance_m[10, 50])


def test_narrow_passage_of_a_corridor_is_a_door() -> None:
    ws = _corridor()
    regions = chamber_regions(ws.grid)
    assert regions[20, 20] != regions[20, 90] and regions[20, 20] > 0 and regions[20, 90] > 0
    doors = find_doors(ws)
    assert len(doors) == 1
    (door,) = doors
    assert door.width_m == pytest.approx(0.8)
    assert set(door.cells[:, 0].tolist()) == set(range(17, 25))
    assert 41 <= door.cells[0, 1] <= 70 and len(set(door.cells[:, 1].tolist())) == 1


def test_p0_returns_the_same_workspace_and_draws_nothing() -> None:
    ws = _two_rooms()
    rng = np.random.default_rng(7)
    before = rng.bit_generator.state
    new, record = change_world(ws, ChangeConfig(rate=0.0), rng, start_cell=(10, 10), goals=[np.array([[10, 50]])])
    assert new is ws
    assert rng.bit_generator.state == before
    assert (record.n_doors_closed, record.n_objects_moved, record.n_candidates_blocked) == (0, 0, 0)


def _three_rooms() -> tuple[Workspace, tuple[int, int], list[np.ndarray]]:
    """Rooms 1 | 2 | 3 in a row, each joined to the next by a 0.8 m door; start in room 2, a
    candidate's success region in room 1 and one in room 3."""
    cells = np.full((42, 92), OCCUPIED, np.uint8)
    cells[1:41, 1:91] = FREE
    for c in (30, 60):
        cells[1:41, c : c + 2] = OCCUPIED
        cells[16:24, c : c + 2] = FREE
    rooms = np.zeros(cells.shape, np.int32)
    rooms[:, :31], rooms[:, 31:61], rooms[:, 61:] = 1, 2, 3
    rooms[cells != FREE] = 0
    ws = Workspace("three", Grid.from_cells(cells), (Room(1, "bedroom"), Room(2, "corridor"), Room(3, "kitchen")), rooms)
    rr, cc = np.mgrid[18:23, 8:13]
    left = np.stack([rr.ravel(), cc.ravel()], axis=-1)
    return ws, (20, 45), [left, left + (0, 70)]


def test_sealing_a_pvp_leaves_another_reachable() -> None:
    ws, start, goals = _three_rooms()
    for seed in range(6):
        new, record = change_world(ws, ChangeConfig(rate=1.0), np.random.default_rng(seed), start_cell=start, goals=goals)
        assert record.n_candidates_blocked == 1
        (blocked,) = record.blocked
        assert not _reachable(new, start, goals[blocked])
        assert _reachable(new, start, goals[1 - blocked])


def test_sealing_without_rooms_uses_a_ring() -> None:
    cells = np.full((62, 62), OCCUPIED, np.uint8)
    cells[1:61, 1:61] = FREE
    ws = Workspace("hall", Grid.from_cells(cells))
    rr, cc = np.mgrid[28:33, 28:33]
    centre = np.stack([rr.ravel(), cc.ravel()], axis=-1)
    goals = [centre, centre + (20, 20)]
    start = (5, 5)
    new, record = change_world(ws, ChangeConfig(rate=1.0), np.random.default_rng(0), start_cell=start, goals=goals)
    assert record.n_candidates_blocked == 1 and record.n_doors_closed == 0
    (blocked,) = record.blocked
    assert len(record.sealed_cells) > 0
    assert not _reachable(new, start, goals[blocked])
    assert _reachable(new, start, goals[1 - blocked])


def test_moved_objects_stay_in_their_room_and_off_the_start() -> None:
    ws, start, goals = _three_rooms()
    cells = ws.grid.cells.copy()
    objects = []
    for i, (x, y, room) in enumerate([(1.0, 3.5, 1), (2.0, 0.6, 1), (4.5, 3.5, 2), (7.5, 0.6, 3), (8.0, 3.5, 3)]):
        obj = WorldObject(i, "chair", (x, y), (0.6, 0.4), room)
        objects.append(obj)
    objects.append(WorldObject(5, "toilet", (5.0, 0.6), (0.6, 0.4), 2))
    ws = Workspace(ws.name, ws.grid, ws.rooms, ws.room_ids, tuple(objects))
    for o in ws.objects:
        oc = ws.object_cells(o)
        cells[oc[:, 0], oc[:, 1]] = OCCUPIED
    ws = Workspace(ws.name, Grid(cells, ws.grid.frame), ws.rooms, ws.room_ids, ws.objects)
    keep = np.zeros(ws.grid.shape, bool)
    keep[start[0] - 8 : start[0] + 9, start[1] - 8 : start[1] + 9] = True
    config = ChangeConfig(rate=1.0, remove_share=0.0)
    for seed in range(5):
        new, record = change_world(ws, config, np.random.default_rng(seed), start_cell=start, goals=goals, keep_clear=keep)
        ids = {m.object_id for m in record.objects}
        assert 5 not in ids  # a fixture never moves
        assert removed_ids(record) == ()
        assert len(ids) >= 3
        occupied_by: dict[tuple[int, int], int] = {}
        for m in record.objects:
            obj = new.objects[m.object_id]
            assert obj.present and obj.solid
            oc = new.object_cells(obj)
            assert len(oc) == 24  # 6 x 4 cells, perhaps turned
            assert (ws.room_ids[oc[:, 0], oc[:, 1]] == obj.room).all()
            assert not keep[oc[:, 0], oc[:, 1]].any()
            assert (new.grid.cells[oc[:, 0], oc[:, 1]] == OCCUPIED).all()
            for cell in map(tuple, oc.tolist()):
                assert occupied_by.setdefault(cell, m.object_id) == m.object_id
        for o in new.objects:  # no object overlaps another
            for cell in map(tuple, new.object_cells(o).tolist()):
                assert occupied_by.setdefault(cell, o.id) == o.id
        assert _reachable(new, start, goals[0]) or _reachable(new, start, goals[1])


def test_removed_objects_leave_the_grid_and_own_no_cells() -> None:
    ws, start, goals = _three_rooms()
    cells = ws.grid.cells.copy()
    obj = WorldObject(0, "chair", (4.5, 3.5), (0.6, 0.4), 2)
    oc = ws.object_cells(obj)
    cells[oc[:, 0], oc[:, 1]] = OCCUPIED
    ws = Workspace(ws.name, Grid(cells, ws.grid.frame), ws.rooms, ws.room_ids, (obj,))
    new, record = change_world(ws, ChangeConfig(rate=1.0, remove_share=1.0), np.random.default_rng(0), start_cell=start, goals=goals)
    assert removed_ids(record) == (0,)
    assert len(new.object_cells(new.objects[0])) == 0
    assert (new.grid.cells[oc[:, 0], oc[:, 1]] == FREE).all()
    assert (ws.grid.cells[oc[:, 0], oc[:, 1]] == OCCUPIED).all()  # the old world is untouched


def test_bad_rate_is_refused() -> None:
    with pytest.raises(AlconError, match="change-rate"):
        ChangeConfig(rate=1.5)


def test_a_door_by_the_start_stays_open() -> None:
    ws = _two_rooms()
    keep = np.zeros(ws.grid.shape, bool)
    keep[6:10, 28:33] = True  # the start stands in the doorway
    new, record = change_world(ws, ChangeConfig(rate=1.0), np.random.default_rng(0), start_cell=(8, 30),
                               goals=[np.array([[30, 50]])], keep_clear=keep)
    assert record.n_doors_closed == 0
    assert (new.grid.cells == ws.grid.cells).all()
