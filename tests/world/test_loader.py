"""Workspace loader and the ``alcon.semantics/1`` sidecar, on a hand-made 6 x 5 map."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from alcon.errors import AlconError
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN
from alcon.world.loader import find_workspaces, load_semantics, load_workspace, semantics_path

# Image order (row 0 = top = max y), 0.1 m cells, origin (0, 0).
PIXELS = np.array(
    [
        [205, 205, 205, 205, 205, 205],
        [205, 0, 0, 0, 0, 205],
        [205, 0, 254, 254, 0, 205],
        [205, 0, 254, 0, 0, 205],
        [205, 205, 205, 205, 205, 205],
    ],
    np.uint8,
)
ROOMS = np.array(
    [
        [0, 0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0],
        [0, 0, 1, 1, 0, 0],
        [0, 0, 2, 2, 0, 0],
        [0, 0, 0, 0, 0, 0],
    ],
    np.uint8,
)
# The toilet fills image cell (row 3, col 3): x = 0.35, y = (5 - 1 - 3 + 0.5) * 0.1 = 0.15.
TOILET: dict[str, Any] = {
    "id": 0,
    "label": "toilet",
    "center": [0.35, 0.15],
    "size": [0.1, 0.1],
    "room": 2,
    "solid": True,
}


def semantics(**overrides: Any) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "format": "alcon.semantics/1",
        "map": "w.yaml",
        "source": "hand made",
        "rooms": [{"id": 1, "type": "kitchen"}, {"id": 2, "type": "restroom"}],
        "room_image": "w.rooms.png",
        "objects": [dict(TOILET)],
    }
    doc.update(overrides)
    return doc


def make_map(folder: Path, sem: dict[str, Any] | None = None, rooms: np.ndarray | None = ROOMS) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "w.pgm").write_bytes(b"P5\n# CREATOR: test\n6 5\n255\n" + PIXELS.tobytes())
    yaml_path = folder / "w.yaml"
    yaml_path.write_text(
        "image: w.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    if rooms is not None:
        Image.fromarray(rooms).save(folder / "w.rooms.png")
    if sem is not None:
        (folder / "w.semantics.json").write_text(json.dumps(sem))
    return yaml_path


def test_load_full_workspace(tmp_path: Path) -> None:
    path = make_map(tmp_path, semantics())
    ws = load_workspace(path)
    assert ws.name == str(path)
    assert ws.source == "hand made"
    assert ws.grid.shape == (5, 6)
    # grid row r = image row 4 - r
    assert ws.grid.cells[2].tolist() == [UNKNOWN, OCCUPIED, FREE, FREE, OCCUPIED, UNKNOWN]
    assert ws.grid.cells[1].tolist() == [UNKNOWN, OCCUPIED, FREE, OCCUPIED, OCCUPIED, UNKNOWN]
    assert [(r.id, r.type) for r in ws.rooms] == [(1, "kitchen"), (2, "restroom")]
    assert ws.room_ids is not None and ws.room_ids.dtype == np.int32
    assert np.array_equal(ws.room_ids, ROOMS[::-1])
    assert ws.room_ids[2, 2] == 1 and ws.room_ids[1, 3] == 2
    (toilet,) = ws.objects
    assert (toilet.id, toilet.label, toilet.center_xy, toilet.size_xy, toilet.room, toilet.solid) == (
        0,
        "toilet",
        (0.35, 0.15),
        (0.1, 0.1),
        2,
        True,
    )
    cell = ws.grid.world_to_cell(np.array(toilet.center_xy))
    assert cell.tolist() == [1, 3]
    assert ws.grid.cells[1, 3] == OCCUPIED
    assert ws.room_type(toilet.room) == "restroom"


def test_no_semantics_file(tmp_path: Path) -> None:
    ws = load_workspace(make_map(tmp_path, None, rooms=None))
    assert (ws.rooms, ws.room_ids, ws.objects, ws.source) == ((), None, (), "")


def test_map_without_rooms(tmp_path: Path) -> None:
    path = make_map(tmp_path, semantics(rooms=[], room_image=None, objects=[]), rooms=None)
    ws = load_workspace(path)
    assert (ws.rooms, ws.room_ids, ws.objects) == ((), None, ())


def test_object_defaults_and_null_room(tmp_path: Path) -> None:
    obj = {"id": 0, "label": "wash basin", "center": [0.25, 0.25], "size": [0.2, 0.1], "room": None}
    ws = load_workspace(make_map(tmp_path, semantics(objects=[obj])))
    assert ws.objects[0].room is None and ws.objects[0].solid is True


def test_sixteen_bit_room_image(tmp_path: Path) -> None:
    path = make_map(tmp_path, semantics(), rooms=None)
    Image.fromarray(ROOMS.astype(np.uint16)).save(tmp_path / "w.rooms.png")
    with Image.open(tmp_path / "w.rooms.png") as im:
        assert im.mode == "I;16"
    ws = load_workspace(path)
    assert ws.room_ids is not None and np.array_equal(ws.room_ids, ROOMS[::-1])


def test_load_semantics_directly(tmp_path: Path) -> None:
    path = make_map(tmp_path, semantics())
    ws = load_workspace(path)
    sem = load_semantics(semantics_path(path), ws.grid.frame)
    assert semantics_path(path) == tmp_path / "w.semantics.json"
    assert sem.rooms == ws.rooms and sem.objects == ws.objects


# ------------------------------------------------------------------------------------------------
# Refusals, each naming the file


def refused(path: Path, *words: str) -> str:
    with pytest.raises(AlconError) as info:
        load_workspace(path)
    message = str(info.value)
    for word in words:
        assert word in message, message
    return message


def test_room_ids_must_be_in_order(tmp_path: Path) -> None:
    rooms = [{"id": 2, "type": "kitchen"}, {"id": 1, "type": "restroom"}]
    refused(make_map(tmp_path, semantics(rooms=rooms)), "w.semantics.json", "1..N")


def test_bad_room_entry(tmp_path: Path) -> None:
    refused(make_map(tmp_path, semantics(rooms=[{"id": 1}])), "w.semantics.json", "rooms[0]")


def test_unlisted_room_id_in_image(tmp_path: Path) -> None:
    rooms = ROOMS.copy()
    rooms[1, 1] = 3
    refused(make_map(tmp_path, semantics(), rooms=rooms), "w.rooms.png", "room id 3", "not listed")


def test_room_image_size_mismatch(tmp_path: Path) -> None:
    refused(make_map(tmp_path, semantics(), rooms=ROOMS[:, :5]), "w.rooms.png", "5x5", "6x5")


def test_room_image_must_be_grey(tmp_path: Path) -> None:
    refused(make_map(tmp_path, semantics(), rooms=np.dstack([ROOMS] * 3)), "w.rooms.png", "RGB")


def test_room_image_missing(tmp_path: Path) -> None:
    refused(make_map(tmp_path, semantics(), rooms=None), "w.rooms.png", "not found")


def test_rooms_without_room_image(tmp_path: Path) -> None:
    refused(make_map(tmp_path, semantics(room_image=None)), "w.semantics.json", "room_image")


def test_corrupt_room_image(tmp_path: Path) -> None:
    path = make_map(tmp_path, semantics())
    (tmp_path / "w.rooms.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    refused(path, "w.rooms.png")


def test_object_centre_outside_map(tmp_path: Path) -> None:
    obj = dict(TOILET, center=[0.35, 0.5])  # y = 0.5 is the top edge: outside [0, 0.5)
    refused(make_map(tmp_path, semantics(objects=[obj])), "w.semantics.json", "objects[0]", "outside")
    obj = dict(TOILET, center=[-0.01, 0.2])
    refused(make_map(tmp_path, semantics(objects=[obj])), "w.semantics.json", "outside")


def test_object_room_not_listed(tmp_path: Path) -> None:
    obj = dict(TOILET, room=7)
    refused(make_map(tmp_path, semantics(objects=[obj])), "w.semantics.json", "room 7", "not listed")


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"id": 1}, ["ids must be 0..M-1"]),
        ({"center": [0.3]}, ["center"]),
        ({"size": [0.1, -0.2]}, ["size"]),
        ({"label": ""}, ["label"]),
        ({"solid": "yes"}, ["solid"]),
    ],
)
def test_bad_object_fields(tmp_path: Path, change: dict[str, Any], words: list[str]) -> None:
    refused(make_map(tmp_path, semantics(objects=[dict(TOILET, **change)])), "w.semantics.json", *words)


def test_object_missing_key(tmp_path: Path) -> None:
    obj = {k: v for k, v in TOILET.items() if k != "size"}
    refused(make_map(tmp_path, semantics(objects=[obj])), "w.semantics.json", "'size'")


def test_malformed_json(tmp_path: Path) -> None:
    path = make_map(tmp_path, None)
    (tmp_path / "w.semantics.json").write_text('{"format": "alcon.semantics/1", "rooms": [}')
    refused(path, "w.semantics.json", "malformed JSON", "line 1")
    (tmp_path / "w.semantics.json").write_text("[1, 2]")
    refused(path, "w.semantics.json", "JSON object")


def test_wrong_format(tmp_path: Path) -> None:
    refused(make_map(tmp_path, semantics(format="alcon.semantics/2")), "w.semantics.json", "alcon.semantics/1")


def test_map_name_mismatch(tmp_path: Path) -> None:
    refused(make_map(tmp_path, semantics(map="other.yaml")), "w.semantics.json", "other.yaml")


def test_map_errors_name_the_yaml(tmp_path: Path) -> None:
    refused(tmp_path / "none.yaml", "none.yaml", "not found")
    path = make_map(tmp_path, semantics())
    path.write_text(path.read_text().replace("origin: [0.0, 0.0, 0.0]", "origin: [0.0, 0.0, 1.0]"))
    refused(path, "w.yaml", "origin yaw != 0 is not supported")


# ------------------------------------------------------------------------------------------------
# find_workspaces


def test_find_workspaces(tmp_path: Path) -> None:
    b = make_map(tmp_path / "set" / "b", None)
    a = make_map(tmp_path / "set" / "a", None)
    (tmp_path / "set" / "top.yaml").write_text("image: x.pgm\n")
    (tmp_path / "set" / "notes.txt").write_text("not a map")
    found = find_workspaces([tmp_path / "set"])
    assert found == sorted([a, b, tmp_path / "set" / "top.yaml"])
    assert find_workspaces([str(b), tmp_path / "set" / "b"]) == [b]  # a file, then its folder: no repeat
    assert find_workspaces([b, a]) == [b, a]


def test_find_workspaces_refusals(tmp_path: Path) -> None:
    with pytest.raises(AlconError, match=r"nowhere.*no such file or folder"):
        find_workspaces([tmp_path / "nowhere"])
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "readme.md").write_text("x")
    with pytest.raises(AlconError, match=r"empty.*no map YAML"):
        find_workspaces([tmp_path / "empty"])
    with pytest.raises(AlconError, match=r"readme.md.*not a map YAML"):
        find_workspaces([tmp_path / "empty" / "readme.md"])
