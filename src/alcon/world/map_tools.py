"""``alcon maps show|convert``: look at maps and convert them, beside the map I/O (SPEC §2, §13).

- :func:`map_info` / :func:`format_info` (``alcon maps show``): size in cells and metres, resolution,
  origin, free, occupied, unknown and traversable area (the robot-centre cells of the main
  component, SPEC §2), rooms with their types and areas, objects with their labels; and the same
  areas on the planning grid the map is resampled to (SPEC §14, :mod:`alcon.world.resample`).
- :func:`convert` (``alcon maps convert``): between a ROS map (YAML + PGM/PNG, via
  :func:`alcon.read_ros_map` / :func:`alcon.write_ros_map`) and a plain occupancy image.

  **Plain image convention** (PNG; PGM and BMP are read too): black = occupied, white = free,
  grey = unknown, row 0 at the top (max y), like a map_server image with ``negate: 0``. An image
  is *read* exactly as map_server reads it with the shared maps' thresholds
  (``occupied_thresh`` 0.65, ``free_thresh`` 0.196) in the chosen ``--mode``: in trinary mode a
  pixel darker than 89 is occupied, lighter than 205 free, anything between unknown; multi-channel
  pixels are averaged. It carries no resolution or origin, so ``--resolution`` is required and the
  origin is (0, 0, 0). A trinary image is *written* as 0 (occupied), 255 (free) and 128 (unknown);
  a ``scale`` or ``raw`` image is the image map_saver writes in that mode (``scale``: RGBA, unknown
  transparent; ``raw``: the values 0..100 as grey, 255 unknown), saved as PNG. Every conversion
  reads back to the same occupancy values.

``alcon maps prior`` writes an episode's drifted prior with :func:`alcon.sim.prior.write_prior_map`:
an episode is the simulator's, not the world's.

Every refusal is an :class:`~alcon.errors.AlconError`.
"""

from __future__ import annotations

import io
import json
import tempfile
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from alcon._io import atomic_write_bytes
from alcon.errors import AlconError
from alcon.world.catalog import PROCEDURAL_BUILDING_PREFIX, is_generated, open_workspace
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.map_io import MODES, RosMap, read_ros_map, rosmap_to_grid, write_ros_map
from alcon.world.resample import PLANNING_RESOLUTION_M, resample_grid
from alcon.world.traversability import ROBOT_RADIUS_M, main_component, traversable_mask
from alcon.world.workspace import Workspace

MAP_SUFFIXES: tuple[str, ...] = (".yaml", ".yml")
IMAGE_SUFFIXES: tuple[str, ...] = (".png", ".pgm", ".bmp")
"""Images that can be read as plain occupancy images (only PNG is written)."""

PNG_FREE, PNG_OCCUPIED, PNG_UNKNOWN = 255, 0, 128


def _kind(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in MAP_SUFFIXES:
        return "yaml"
    if suffix in IMAGE_SUFFIXES:
        return "image"
    raise AlconError("not a map: expected a .yaml map or a .png/.pgm/.bmp image", source=path)


def _check_mode(mode: str | None) -> str | None:
    if mode is None:
        return None
    m = mode.strip().lower()
    if m not in MODES:
        raise AlconError(f"unknown map mode {mode!r} (trinary, scale or raw)")
    return m


def _check_resolution(resolution: float | None, path: Path) -> float:
    if resolution is None:
        raise AlconError("an image has no resolution: pass --resolution (metres per cell)", source=path)
    if not np.isfinite(resolution) or resolution <= 0:
        raise AlconError(f"--resolution must be > 0, got {resolution}")
    return float(resolution)


def read_image_map(path: str | Path, resolution: float, mode: str = "trinary") -> RosMap:
    """A plain occupancy image as map_server would read it (see the module doc), origin (0, 0, 0)."""
    path = Path(path)
    if not path.is_file():
        raise AlconError("image file not found" if not path.exists() else "not a file", source=path)
    text = (
        f"image: {json.dumps(str(path.resolve()))}\nresolution: {float(resolution)!r}\norigin: [0.0, 0.0, 0.0]\n"
        f"negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: {mode}\n"
    )
    with tempfile.TemporaryDirectory(prefix="alcon-map-") as tmp:
        yaml_path = Path(tmp) / (path.stem + ".yaml")
        yaml_path.write_text(text, encoding="utf-8")
        try:
            return read_ros_map(yaml_path)
        except AlconError as err:
            raise AlconError(err.problem, source=path) from None


def load_map(path: str | Path, resolution: float | None = None, mode: str | None = None) -> RosMap:
    """A ROS map YAML (``resolution`` must then be None) or a plain image (``resolution`` required)."""
    path = Path(path)
    mode = _check_mode(mode)
    if _kind(path) == "yaml":
        if resolution is not None:
            raise AlconError("--resolution applies to image input only; a map YAML has its own", source=path)
        return read_ros_map(path)
    return read_image_map(path, _check_resolution(resolution, path), mode or "trinary")


def image_bytes(m: RosMap, mode: str = "trinary") -> bytes:
    """The plain PNG of a map (see the module doc)."""
    mode = _check_mode(mode) or "trinary"
    flat = replace(m, origin=(m.origin[0], m.origin[1], 0.0))  # an image has no pose
    if mode == "trinary":
        cells = rosmap_to_grid(flat).cells
        lut = np.empty(3, np.uint8)
        lut[FREE], lut[OCCUPIED], lut[UNKNOWN] = PNG_FREE, PNG_OCCUPIED, PNG_UNKNOWN
        pixels = lut[cells][::-1]
        img = Image.fromarray(np.ascontiguousarray(pixels), "L")
    else:
        with tempfile.TemporaryDirectory(prefix="alcon-map-") as tmp:
            target = Path(tmp) / "map.yaml"
            write_ros_map(flat, target, mode=mode)
            written = target.with_name("map.png" if mode == "scale" else "map.pgm")
            with Image.open(written) as opened:
                opened.load()
                img = opened.copy()
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


@dataclass(frozen=True)
class Conversion:
    """What :func:`convert` wrote."""

    written: tuple[Path, ...]
    """Files written (YAML and image, or the PNG)."""
    map: RosMap
    """The map converted."""
    mode: str
    """Mode used for the output."""


def convert(src: str | Path, dst: str | Path, resolution: float | None = None, mode: str | None = None) -> Conversion:
    """Convert ``src`` to ``dst``, each a ROS map YAML or a PNG, chosen by suffix.

    ``mode`` is the output's map mode and, for an image input, how its pixels are read (default:
    the input YAML's mode, or trinary). The output is written atomically.
    """
    src, dst = Path(src), Path(dst)
    mode = _check_mode(mode)
    m = load_map(src, resolution, mode)
    out_mode = mode or m.mode
    out_kind = _kind(dst)
    if not dst.parent.is_dir():
        raise AlconError("folder does not exist", source=dst.parent)
    if src.resolve() == dst.resolve():
        raise AlconError("input and output are the same file", source=dst)
    if out_kind == "yaml":
        write_ros_map(m, dst, mode=out_mode)
        image = dst.with_name(dst.stem + (".png" if out_mode == "scale" else ".pgm"))
        return Conversion((dst, image), m, out_mode)
    if dst.suffix.lower() != ".png":
        raise AlconError("images are written as PNG: name the output .png", source=dst)
    atomic_write_bytes(dst, image_bytes(m, out_mode))
    return Conversion((dst,), m, out_mode)


# --------------------------------------------------------------------------------------------------
# show


def _areas(grid: Grid) -> dict[str, Any]:
    """Size, placement and free, occupied, unknown and traversable area of a grid."""
    cell_m2 = grid.resolution_m**2
    h, w = grid.shape
    width_m, height_m = grid.frame.size_m
    trav = main_component(traversable_mask(grid))
    return {
        "size_cells": [w, h],
        "size_m": [float(width_m), float(height_m)],
        "resolution_m": float(grid.resolution_m),
        "origin_xy": [float(grid.frame.origin_xy[0]), float(grid.frame.origin_xy[1])],
        "free_m2": float(grid.free.sum() * cell_m2),
        "occupied_m2": float(grid.occupied.sum() * cell_m2),
        "unknown_m2": float(grid.unknown.sum() * cell_m2),
        "traversable_m2": float(trav.sum() * cell_m2),
    }


def map_info(
    name: str, resolution: float | None = None, furnish_seed: int | None = None,
    planning_resolution_m: float = PLANNING_RESOLUTION_M,
) -> dict[str, Any]:
    """Facts about a workspace (map YAML with its semantics, a generated ``procedural:<seed>`` or
    ``procedural-building:<seed>``) or a plain image.

    ``furnish_seed`` adds the benchmark's furniture to a real map first (None: the map as stored).
    ``planning`` holds the areas on the planning grid of ``planning_resolution_m`` cells, the grid
    the simulator and :class:`alcon.WaypointPlanner` plan on.
    """
    if not np.isfinite(planning_resolution_m) or planning_resolution_m <= 0:
        raise AlconError(f"--planning-resolution must be > 0, got {planning_resolution_m}")
    furnished = False
    if is_generated(name):
        ws = open_workspace(name)
        source = "procedural office floor" if name.startswith(PROCEDURAL_BUILDING_PREFIX) else "procedural home"
    else:
        path = Path(name)
        if _kind(path) == "image":
            grid = rosmap_to_grid(read_image_map(path, _check_resolution(resolution, path)), source=path)
            ws = Workspace(name=str(path), grid=grid)
            source = "plain occupancy image"
        else:
            if resolution is not None:
                raise AlconError("--resolution applies to image input only; a map YAML has its own", source=path)
            ws = open_workspace(str(path), furnish_seed)
            source = ws.source or "map YAML"
            furnished = furnish_seed is not None
    grid = ws.grid
    cell_m2 = grid.resolution_m**2
    areas = _areas(grid)
    plan = resample_grid(grid, planning_resolution_m)
    rooms = []
    for room in ws.rooms:
        cells = ws.room_ids == room.id if ws.room_ids is not None else np.zeros(grid.shape, bool)
        rooms.append(
            {
                "id": room.id,
                "type": room.type,
                "area_m2": float(cells.sum() * cell_m2),
                "free_m2": float((cells & grid.free).sum() * cell_m2),
            }
        )
    objects = [
        {
            "id": o.id,
            "label": o.label,
            "center_xy": [float(o.center_xy[0]), float(o.center_xy[1])],
            "size_xy": [float(o.size_xy[0]), float(o.size_xy[1])],
            "room": o.room,
            "room_type": ws.room_type(o.room),
            "solid": bool(o.solid),
        }
        for o in ws.objects
    ]
    return {
        "name": ws.name,
        "source": source,
        **areas,
        "planning": dict(areas) if plan is grid else _areas(plan),
        "rooms": rooms,
        "objects": objects,
        "furnished": furnished,
    }


def format_info(info: dict[str, Any]) -> str:
    """Human-readable text of :func:`map_info`."""
    w, h = info["size_cells"]
    wm, hm = info["size_m"]
    lines = [
        f"map          {info['name']}",
        f"size         {w} x {h} cells, {wm:.1f} x {hm:.1f} m",
        f"resolution   {info['resolution_m']:g} m/cell, origin ({info['origin_xy'][0]:g}, {info['origin_xy'][1]:g})",
        f"free         {info['free_m2']:.1f} m2 (occupied {info['occupied_m2']:.1f} m2, unknown {info['unknown_m2']:.1f} m2)",
        f"traversable  {info['traversable_m2']:.1f} m2 (robot centres, radius {ROBOT_RADIUS_M:g} m, main component)",
    ]
    plan = info["planning"]
    pw, ph = plan["size_cells"]
    lines += [
        f"planning     {plan['resolution_m']:g} m/cell: {pw} x {ph} cells; free {plan['free_m2']:.1f} m2 "
        f"(occupied {plan['occupied_m2']:.1f} m2, unknown {plan['unknown_m2']:.1f} m2), traversable {plan['traversable_m2']:.1f} m2",
    ]
    rooms = info["rooms"]
    lines.append(f"rooms        {len(rooms)}")
    for r in rooms:
        lines.append(f"  {r['id']:>3}  {r['type']:<16} {r['area_m2']:7.1f} m2  (free {r['free_m2']:.1f} m2)")
    objects = info["objects"]
    counts = Counter(o["label"] for o in objects)
    summary = ", ".join(f"{label} {n}" for label, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))
    lines.append(f"objects      {len(objects)}" + (f": {summary}" if objects else ""))
    for o in objects:
        room = f"room {o['room']} ({o['room_type']})" if o["room"] is not None else "no room"
        solid = "" if o["solid"] else ", not solid"
        lines.append(
            f"  {o['id']:>3}  {o['label']:<16} at ({o['center_xy'][0]:.2f}, {o['center_xy'][1]:.2f}) m, "
            f"{o['size_xy'][0]:.2f} x {o['size_xy'][1]:.2f} m, {room}{solid}"
        )
    return "\n".join(lines)
