"""Workspaces from map files: ROS map YAML + image, plus the ``alcon.semantics/1`` sidecar.

The sidecar format (``NAME.semantics.json`` and ``NAME.rooms.png`` beside ``NAME.yaml``) is
specified in the data README §1.4-1.5. Every refusal is an :class:`AlconError` naming the file.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from alcon.errors import AlconError
from alcon.world.grid import GridFrame
from alcon.world.map_io import read_ros_map, rosmap_to_grid
from alcon.world.trajectory import read_trajectory
from alcon.world.workspace import Room, Workspace, WorldObject

SEMANTICS_FORMAT: str = "alcon.semantics/1"
SEMANTICS_SUFFIX: str = ".semantics.json"

_ROOM_IMAGE_MODES: tuple[str, ...] = ("L", "I;16", "I;16B", "I;16L", "I;16N", "I")


@dataclass(frozen=True, eq=False)
class Semantics:
    """The validated content of one ``NAME.semantics.json``."""

    rooms: tuple[Room, ...]
    """Rooms in id order (ids 1..N)."""
    room_ids: NDArray[np.int32] | None
    """Per-cell room id (0 = none), row 0 = min y; None when there are no rooms."""
    objects: tuple[WorldObject, ...]
    """Objects in id order (ids 0..M-1)."""
    source: str
    """The file's free-text provenance."""
    furnished: bool = False
    """Whether the map is furnished already (``"furnished": true``, a log workspace's sidecar):
    then it is not furnished again."""


def semantics_path(path_to_yaml: str | Path) -> Path:
    """``NAME.semantics.json`` beside ``NAME.yaml``."""
    path = Path(path_to_yaml)
    return path.with_name(path.stem + SEMANTICS_SUFFIX)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _finite(v: Any) -> bool:
    """A finite int or float (not bool); an int too large for a float is not finite."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _pair(value: Any, what: str, source: Path) -> tuple[float, float]:
    ok = isinstance(value, list) and len(value) == 2 and all(_finite(v) for v in value)
    if not ok:
        text = repr(value)
        raise AlconError(f"{what} must be two finite numbers, got {text if len(text) <= 60 else text[:57] + '...'}", source=source)
    return float(value[0]), float(value[1])


def _read_json(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise AlconError("semantics file not found", source=path) from None
    except json.JSONDecodeError as exc:
        raise AlconError(f"malformed JSON at line {exc.lineno}: {exc.msg}", source=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise AlconError(f"cannot read semantics file ({exc.__class__.__name__})", source=path) from None
    except RecursionError:
        raise AlconError("malformed JSON: nested too deeply", source=path) from None
    except ValueError as exc:  # int() of a number with more than 4300 digits
        raise AlconError(f"malformed JSON: {str(exc)[:60]}", source=path) from None
    if not isinstance(doc, dict):
        raise AlconError("malformed semantics: expected a JSON object", source=path)
    return doc


def _rooms(doc: dict[str, Any], source: Path) -> tuple[Room, ...]:
    raw = doc.get("rooms", [])
    if not isinstance(raw, list):
        raise AlconError("'rooms' must be a list", source=source)
    rooms: list[Room] = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, dict) or not _is_int(entry.get("id")) or not isinstance(entry.get("type"), str):
            raise AlconError(f"rooms[{i}] must be {{'id': int, 'type': str}}, got {entry!r}", source=source)
        if entry["id"] != i + 1:
            raise AlconError(f"room ids must be 1..N in order: rooms[{i}] has id {entry['id']}", source=source)
        rooms.append(Room(id=i + 1, type=entry["type"]))
    return tuple(rooms)


def _room_image(path: Path, frame: GridFrame, n_rooms: int, source: Path) -> NDArray[np.int32]:
    """Per-cell room ids from the room PNG (8- or 16-bit grey), flipped to row 0 = min y."""
    try:
        with Image.open(path) as im:
            im.load()
            mode, size = im.mode, im.size
            arr = np.asarray(im).astype(np.int64) if mode in _ROOM_IMAGE_MODES else None
    except FileNotFoundError:
        raise AlconError("room image not found", source=path) from None
    except (UnidentifiedImageError, Image.DecompressionBombError):
        raise AlconError("room image is not a readable image", source=path) from None
    except (OSError, SyntaxError, ValueError, EOFError) as exc:
        raise AlconError(f"corrupt or truncated room image ({exc})", source=path) from None
    if arr is None:
        raise AlconError(f"room image must be 8-bit or 16-bit grey, got mode {mode}", source=path)
    rows, cols = frame.shape
    if size != (cols, rows):
        raise AlconError(f"room image is {size[0]}x{size[1]}, the map is {cols}x{rows}", source=path)
    unlisted = arr[(arr < 0) | (arr > n_rooms)]
    if unlisted.size:
        raise AlconError(
            f"room id {int(unlisted.min())} in the room image is not listed in 'rooms' of {source.name}",
            source=path,
        )
    # data README §1.5: every listed room owns at least one cell of the room image.
    present = np.zeros(n_rooms + 1, dtype=bool)
    present[np.unique(arr)] = True
    absent = np.flatnonzero(~present[1:]) + 1
    if absent.size:
        raise AlconError(f"room {int(absent[0])} is listed in 'rooms' but has no cell in {path.name}", source=source)
    return np.ascontiguousarray(arr[::-1], dtype=np.int32)


def _objects(doc: dict[str, Any], frame: GridFrame, n_rooms: int, source: Path) -> tuple[WorldObject, ...]:
    raw = doc.get("objects", [])
    if not isinstance(raw, list):
        raise AlconError("'objects' must be a list", source=source)
    objects: list[WorldObject] = []
    for i, entry in enumerate(raw):
        where = f"objects[{i}]"
        if not isinstance(entry, dict):
            raise AlconError(f"{where} must be an object, got {entry!r}", source=source)
        for key in ("id", "label", "center", "size"):
            if key not in entry:
                raise AlconError(f"{where} has no '{key}'", source=source)
        if not _is_int(entry["id"]) or entry["id"] != i:
            raise AlconError(f"object ids must be 0..M-1 in order: {where} has id {entry['id']!r}", source=source)
        label = entry["label"]
        if not isinstance(label, str) or not label:
            raise AlconError(f"{where} label must be a non-empty string, got {label!r}", source=source)
        center = _pair(entry["center"], f"{where} center", source)
        size = _pair(entry["size"], f"{where} size", source)
        if size[0] < 0 or size[1] < 0:
            raise AlconError(f"{where} size must not be negative, got {list(size)}", source=source)
        if not bool(frame.contains(frame.world_to_cell(np.asarray(center)))):
            width_m, height_m = frame.size_m
            raise AlconError(
                f"{where} ({label}) centre {list(center)} lies outside the map "
                f"({width_m:g} x {height_m:g} m from origin {list(frame.origin_xy)})",
                source=source,
            )
        room = entry.get("room")
        if room is not None and (not _is_int(room) or not 1 <= room <= n_rooms):
            raise AlconError(f"{where} ({label}) room {room!r} is not listed in 'rooms'", source=source)
        solid = entry.get("solid", True)
        if not isinstance(solid, bool):
            raise AlconError(f"{where} solid must be true or false, got {solid!r}", source=source)
        objects.append(WorldObject(id=i, label=label, center_xy=center, size_xy=size, room=room, solid=solid))
    return tuple(objects)


def load_semantics(path: str | Path, frame: GridFrame, map_name: str | None = None) -> Semantics:
    """Read and validate an ``alcon.semantics/1`` file (data README §1.4-1.5) for a map of ``frame``.

    ``map_name``, when given, must equal the file's ``map`` entry (the YAML file name). The room
    image is relative to the semantics file's folder.
    """
    path = Path(path)
    doc = _read_json(path)
    if doc.get("format") != SEMANTICS_FORMAT:
        raise AlconError(f"format must be {SEMANTICS_FORMAT!r}, got {doc.get('format')!r}", source=path)
    if map_name is not None and "map" in doc and doc["map"] != map_name:
        raise AlconError(f"'map' is {doc['map']!r}, expected {map_name!r}", source=path)
    source = doc.get("source", "")
    if not isinstance(source, str):
        raise AlconError("'source' must be a string", source=path)
    rooms = _rooms(doc, path)
    image = doc.get("room_image")
    room_ids: NDArray[np.int32] | None = None
    if image is not None:
        if not isinstance(image, str) or not image:
            raise AlconError(f"'room_image' must be a file name or null, got {image!r}", source=path)
        ids = _room_image(path.parent / image, frame, len(rooms), path)
        room_ids = ids if rooms else None
    elif rooms:
        raise AlconError("'rooms' is not empty but 'room_image' is null", source=path)
    objects = _objects(doc, frame, len(rooms), path)
    furnished = doc.get("furnished", False)
    if not isinstance(furnished, bool):
        raise AlconError(f"'furnished' must be true or false, got {furnished!r}", source=path)
    return Semantics(rooms=rooms, room_ids=room_ids, objects=objects, source=source, furnished=furnished)


def load_workspace(path_to_yaml: str | Path) -> Workspace:
    """The :class:`Workspace` of a map YAML: its grid, plus rooms and objects when
    ``NAME.semantics.json`` lies beside it (else none), and the trajectory when
    ``NAME.trajectory.csv`` does (:mod:`alcon.world.trajectory`). ``name`` is ``str(path_to_yaml)``.
    A sidecar marked furnished gives ``meta["furnished"] = True``."""
    path = Path(path_to_yaml)
    grid = rosmap_to_grid(read_ros_map(path), source=path)
    trajectory = read_trajectory(path)
    sem_path = semantics_path(path)
    if not sem_path.exists():
        return Workspace(name=str(path_to_yaml), grid=grid, trajectory=trajectory)
    sem = load_semantics(sem_path, grid.frame, map_name=path.name)
    return Workspace(
        name=str(path_to_yaml),
        grid=grid,
        rooms=sem.rooms,
        room_ids=sem.room_ids,
        objects=sem.objects,
        source=sem.source,
        meta={"furnished": True} if sem.furnished else {},
        trajectory=trajectory,
    )


def find_workspaces(paths: Sequence[str | Path]) -> list[Path]:
    """Map YAML files named by ``paths``: a file is taken as is (``.yaml``/``.yml``), a folder
    gives all ``*.yaml`` below it, sorted. Order follows ``paths``; repeats are dropped."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    found: list[Path] = []
    seen: set[Path] = set()
    for entry in paths:
        p = Path(entry)
        if p.is_dir():
            files = sorted(f for f in p.rglob("*.yaml") if f.is_file())
            if not files:
                raise AlconError("no map YAML files (*.yaml) in this folder", source=p)
        elif p.is_file():
            if p.suffix.lower() not in (".yaml", ".yml"):
                raise AlconError("not a map YAML file (expected .yaml)", source=p)
            files = [p]
        else:
            raise AlconError("no such file or folder", source=p)
        for f in files:
            key = f.resolve()
            if key not in seen:
                seen.add(key)
                found.append(f)
    return found
