"""The shared real floor plans (``shared/data/workspaces``): load, round trip, README guarantees."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from alcon.world.grid import FREE, OCCUPIED, UNKNOWN
from alcon.world.loader import find_workspaces, load_workspace
from alcon.world.map_io import read_ros_map, write_ros_map
from alcon.world.traversability import main_component, traversable_mask

ROUND_TRIP = ["apartments/r2v_0435271f_0003", "buildings/willow_full", "buildings/kth_50052748"]


def pgm_pixels(path: Path) -> NDArray[np.uint8]:
    """The image-order pixels of a binary PGM, header parsed independently of map_io."""
    data = path.read_bytes()
    tokens: list[bytes] = []
    i = 0
    while len(tokens) < 4:
        if data[i : i + 1].isspace():
            i += 1
        elif data[i : i + 1] == b"#":
            i = data.index(b"\n", i) + 1
        else:
            j = i
            while not data[j : j + 1].isspace():
                j += 1
            tokens.append(data[i:j])
            i = j
    assert tokens[0] == b"P5" and tokens[3] == b"255"
    w, h = int(tokens[1]), int(tokens[2])
    assert len(data) - (i + 1) == w * h
    return np.frombuffer(data[i + 1 :], np.uint8).reshape(h, w)


@pytest.mark.parametrize("stem", ROUND_TRIP)
def test_bit_exact_round_trip(shared_workspaces: Path, tmp_path: Path, stem: str) -> None:
    src = shared_workspaces / f"{stem}.yaml"
    first = read_ros_map(src)
    out = tmp_path / src.name
    write_ros_map(first, out)
    again = read_ros_map(out)
    assert np.array_equal(first.data, again.data)
    assert (again.resolution, again.origin, again.negate) == (first.resolution, first.origin, first.negate)
    assert (again.occupied_thresh, again.free_thresh) == (first.occupied_thresh, first.free_thresh)
    assert np.array_equal(pgm_pixels(out.with_suffix(".pgm")), pgm_pixels(src.with_suffix(".pgm")))
    assert out.read_text() == src.read_text()  # the same six YAML lines


def test_raw_round_trip_on_shared_map(shared_workspaces: Path, tmp_path: Path) -> None:
    first = read_ros_map(shared_workspaces / "apartments/r2v_0435271f_0003.yaml")
    for mode in ("raw", "scale"):
        write_ros_map(first, tmp_path / f"{mode}.yaml", mode=mode)
        assert np.array_equal(read_ros_map(tmp_path / f"{mode}.yaml").data, first.data), mode


def test_readme_cell_formula(shared_workspaces: Path) -> None:
    """Data README §1.3: col = floor(x / 0.1), image row = H - 1 - floor(y / 0.1)."""
    path = shared_workspaces / "apartments/r2v_0435271f_0003.yaml"
    ws = load_workspace(path)
    pixels = pgm_pixels(path.with_suffix(".pgm"))
    h = pixels.shape[0]
    expected = np.select([pixels[::-1] == 254, pixels[::-1] == 0], [FREE, OCCUPIED], UNKNOWN)
    assert np.array_equal(ws.grid.cells, expected)
    assert ws.objects
    for obj in ws.objects:
        x, y = obj.center_xy
        col, image_row = math.floor(x / 0.1), h - 1 - math.floor(y / 0.1)
        assert obj.solid and pixels[image_row, col] == 0
        cell = ws.grid.world_to_cell(np.array([x, y]))
        assert cell.tolist() == [h - 1 - image_row, col]
        assert ws.grid.cells[cell[0], cell[1]] == OCCUPIED
        cx, cy = ws.grid.cell_to_world(cell)
        assert cx == pytest.approx((col + 0.5) * 0.1) and cy == pytest.approx((h - 1 - image_row + 0.5) * 0.1)


def test_every_shared_map_loads(shared_workspaces: Path) -> None:
    """All 321 maps load, match the manifest, and keep the README §1.5-1.6 guarantees."""
    with open(shared_workspaces / "manifest.csv", newline="") as fh:
        manifest = {row["name"]: row for row in csv.DictReader(fh)}
    paths = find_workspaces([shared_workspaces])
    assert len(paths) == len(manifest) == 321
    problems: list[str] = []
    for path in paths:
        ws = load_workspace(path)
        row = manifest[path.stem]
        width_m, height_m = ws.grid.frame.size_m
        if abs(width_m - float(row["width_m"])) > 0.051 or abs(height_m - float(row["height_m"])) > 0.051:
            problems.append(f"{path.stem}: size {width_m} x {height_m}")
        if abs(ws.grid.free.sum() * 0.01 - float(row["free_m2"])) > 0.006:
            problems.append(f"{path.stem}: free area {ws.grid.free.sum() * 0.01}")
        if (len(ws.rooms), len(ws.objects)) != (int(row["n_rooms"]), int(row["n_objects"])):
            problems.append(f"{path.stem}: {len(ws.rooms)} rooms, {len(ws.objects)} objects")
        traversable = traversable_mask(ws.grid)
        main = main_component(traversable)
        if not main.any() or main.sum() < 0.9 * traversable.sum():
            problems.append(f"{path.stem}: main component {main.sum()} of {traversable.sum()}")
        for obj in ws.objects:
            r, c = ws.grid.world_to_cell(np.array(obj.center_xy))
            if obj.solid and ws.grid.cells[r, c] != OCCUPIED:
                problems.append(f"{path.stem}: object {obj.id} centre not occupied")
        if ws.rooms:
            assert ws.room_ids is not None
            free_per_room = np.bincount(ws.room_ids[ws.grid.free], minlength=len(ws.rooms) + 1)
            if (free_per_room[1:] == 0).any():
                problems.append(f"{path.stem}: a room without free cells")
    assert not problems, problems[:10]
