"""Everyday objects and where they stand: the room-type priors used to furnish maps.

The table ships with the package (``alcon/world/data/room_objects.csv``); it was derived by hand
from the ProcTHOR / AI2-THOR metadata (Apache-2.0, see the file's header lines and data README §6).
Weights follow ProcTHOR: 0 never, 1 allowed but rare, 2 typical, given for the four table room
types ``kitchen``, ``living room``, ``bedroom`` and ``bathroom``. :func:`table_room_type` maps the
room types of the shared maps onto them.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from types import MappingProxyType

from alcon.errors import AlconError

TABLE_ROOM_TYPES: tuple[str, ...] = ("kitchen", "living room", "bedroom", "bathroom")
"""The room types the table has weights for."""

ROOM_TYPE_TO_TABLE: Mapping[str, str | None] = MappingProxyType(
    {
        "kitchen": "kitchen",
        "living room": "living room",
        # Hallways and unlabelled space get living-room things (shelves, plants, chairs, sofas,
        # bins): in the building floors (KTH rooms are all "unknown") this is office-like furniture.
        "entrance": "living room",
        "corridor": "living room",
        "unknown": "living room",
        "bedroom": "bedroom",
        "walk-in closet": "bedroom",
        "bathroom": "bathroom",
        "restroom": "bathroom",
        "washing room": "bathroom",
        # Balconies are outdoors; the table has no outdoor priors, so they stay empty.
        "balcony": None,
    }
)
"""Room type of the shared maps (data README §1.4) -> table room type (None: no furniture)."""

DEFAULT_TABLE_ROOM_TYPE = "living room"
"""Table room type for a room type not in :data:`ROOM_TYPE_TO_TABLE` (e.g. ``"office"``)."""


def table_room_type(room_type: str | None) -> str | None:
    """The table room type whose weights apply to a room of ``room_type``.

    kitchen -> kitchen; living room, entrance, corridor, unknown -> living room; bedroom,
    walk-in closet -> bedroom; bathroom, restroom, washing room -> bathroom; balcony -> None
    (nothing is placed). Any other type, and ``None`` (space without rooms, e.g. the UT-AMRL and
    Willow building floors), gets ``"living room"``, which in a building reads as office furniture.
    """
    if room_type is None:
        return DEFAULT_TABLE_ROOM_TYPE
    key = room_type.strip().lower().replace("_", " ")
    return ROOM_TYPE_TO_TABLE.get(key, DEFAULT_TABLE_ROOM_TYPE)


@dataclass(frozen=True)
class ObjectType:
    """One kind of object: where it is placed and how big it is."""

    label: str
    """Lower-case English with spaces, e.g. ``"arm chair"``."""
    weights: Mapping[str, float] = field(hash=False)
    """Placement weight per table room type (0 never, 1 rare, 2 typical)."""
    size_xy_m: tuple[float, float]
    """Footprint (m) in its unrotated pose, the longer side first."""
    solid: bool
    """Floor-standing (an obstacle in the grid); False for things standing on a counter or table."""
    multiple: bool
    """Whether a room may hold more than one."""

    def weight(self, table_type: str | None) -> float:
        """Weight in a table room type (0 for None or a type the table lacks)."""
        if table_type is None:
            return 0.0
        return float(self.weights.get(table_type, 0.0))


_BOOL = {"true": True, "false": False}


def _parse(text: str, source: str) -> tuple[ObjectType, ...]:
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    reader = csv.DictReader(io.StringIO("\n".join(lines)))
    need = {"label", *TABLE_ROOM_TYPES, "size_x_m", "size_y_m", "solid", "multiple_per_room"}
    missing = need - set(reader.fieldnames or ())
    if missing:
        raise AlconError(f"object table lacks columns {sorted(missing)}", source)
    out = []
    for row in reader:
        try:
            weights = MappingProxyType({t: float(row[t]) for t in TABLE_ROOM_TYPES})
            size = (float(row["size_x_m"]), float(row["size_y_m"]))
            solid = _BOOL[row["solid"].strip().lower()]
            multiple = _BOOL[row["multiple_per_room"].strip().lower()]
        except (KeyError, ValueError) as err:
            raise AlconError(f"bad object table row {row!r}: {err}", source) from None
        out.append(ObjectType(row["label"].strip(), weights, size, solid, multiple))
    return tuple(out)


@lru_cache(maxsize=1)
def load_object_table() -> tuple[ObjectType, ...]:
    """The packaged object table, in label order (read once, then cached)."""
    path = resources.files("alcon.world").joinpath("data").joinpath("room_objects.csv")
    return _parse(path.read_text(encoding="utf-8"), "alcon/world/data/room_objects.csv")


def object_type(label: str) -> ObjectType:
    """The table entry for ``label``; AlconError if the table has none."""
    for t in load_object_table():
        if t.label == label:
            return t
    raise AlconError(f"no object type {label!r} in the object table")
