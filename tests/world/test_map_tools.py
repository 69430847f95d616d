"""``alcon maps show|convert`` and :mod:`alcon.world.map_tools`."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from alcon.cli import main
from alcon.errors import AlconError
from alcon.sim.scene import Scene
from alcon.world import map_tools
from alcon.world.catalog import open_workspace
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.map_io import RosMap, grid_to_rosmap, read_ros_map, rosmap_to_grid, write_ros_map


def small_map(values=(-1, 0, 100), shape=(7, 9), resolution=0.05, origin=(1.5, -2.0, 0.0)) -> RosMap:
    rng = np.random.default_rng(3)
    data = rng.choice(np.array(values, dtype=np.int8), size=shape)
    return RosMap(data=data, resolution=resolution, origin=origin)


def write_png(path, pixels, mode="L"):
    Image.fromarray(np.asarray(pixels, dtype=np.uint8), mode).save(path)
    return path


# ----------------------------------------------------------------------------------------- convert


def test_yaml_to_png_and_back_keeps_every_trinary_value(tmp_path):
    m = small_map()
    write_ros_map(m, tmp_path / "a.yaml")
    map_tools.convert(tmp_path / "a.yaml", tmp_path / "a.png")
    with Image.open(tmp_path / "a.png") as im:
        pixels = np.asarray(im)
    assert im.mode == "L" and set(np.unique(pixels)) <= {0, 128, 255}
    # PNG row 0 is the top (max y): the last data row.
    expected = np.where(m.data[::-1] == 0, 255, np.where(m.data[::-1] == 100, 0, 128))
    np.testing.assert_array_equal(pixels, expected)
    map_tools.convert(tmp_path / "a.png", tmp_path / "b.yaml", resolution=0.05)
    back = read_ros_map(tmp_path / "b.yaml")
    np.testing.assert_array_equal(back.data, m.data)
    assert back.resolution == 0.05 and back.origin == (0.0, 0.0, 0.0)
    assert (tmp_path / "b.pgm").is_file()


@pytest.mark.parametrize("mode", ["scale", "raw"])
def test_scale_and_raw_round_trip_through_png(tmp_path, mode):
    m = small_map(values=(-1, 0, 13, 50, 87, 100))
    write_ros_map(m, tmp_path / "a.yaml", mode=mode)
    result = map_tools.convert(tmp_path / "a.yaml", tmp_path / "a.png")
    assert result.mode == mode  # the input's mode by default
    map_tools.convert(tmp_path / "a.png", tmp_path / "b.yaml", resolution=0.05, mode=mode)
    np.testing.assert_array_equal(read_ros_map(tmp_path / "b.yaml").data, m.data)


def test_yaml_to_yaml_changes_the_mode(tmp_path):
    m = small_map(values=(-1, 0, 40, 100))
    write_ros_map(m, tmp_path / "a.yaml", mode="raw")
    result = map_tools.convert(tmp_path / "a.yaml", tmp_path / "b.yaml", mode="scale")
    assert [p.name for p in result.written] == ["b.yaml", "b.png"]
    back = read_ros_map(tmp_path / "b.yaml")
    assert back.mode == "scale" and back.origin == m.origin
    np.testing.assert_array_equal(back.data, m.data)


def test_png_input_convention(tmp_path):
    # black occupied, white free, mid-grey and ROS's 205 unknown; an RGB image is averaged.
    grey = np.array([[0, 255, 128, 205, 254, 60]], np.uint8)
    m = map_tools.load_map(write_png(tmp_path / "g.png", grey), resolution=0.1)
    assert m.data.tolist() == [[100, 0, -1, -1, 0, 100]]
    rgb = np.zeros((1, 2, 3), np.uint8)
    rgb[0, 0] = (255, 255, 255)
    rgb[0, 1] = (255, 0, 0)  # mean 85: occupied
    m = map_tools.load_map(write_png(tmp_path / "c.png", rgb, "RGB"), resolution=0.1)
    assert m.data.tolist() == [[0, 100]]
    grid = rosmap_to_grid(map_tools.load_map(tmp_path / "g.png", resolution=0.1))
    assert grid.cells.tolist() == [[OCCUPIED, FREE, UNKNOWN, UNKNOWN, FREE, OCCUPIED]]


def test_convert_refusals(tmp_path):
    write_ros_map(small_map(), tmp_path / "a.yaml")
    png = write_png(tmp_path / "p.png", np.zeros((3, 3)))
    with pytest.raises(AlconError, match="--resolution"):
        map_tools.convert(png, tmp_path / "b.yaml")
    with pytest.raises(AlconError, match="image input only"):
        map_tools.convert(tmp_path / "a.yaml", tmp_path / "b.png", resolution=0.1)
    with pytest.raises(AlconError, match="> 0"):
        map_tools.convert(png, tmp_path / "b.yaml", resolution=-1)
    with pytest.raises(AlconError, match="not a map"):
        map_tools.convert(tmp_path / "a.yaml", tmp_path / "b.txt")
    with pytest.raises(AlconError, match="PNG"):
        map_tools.convert(tmp_path / "a.yaml", tmp_path / "b.bmp")
    with pytest.raises(AlconError, match="same file"):
        map_tools.convert(tmp_path / "a.yaml", tmp_path / "a.yaml")
    with pytest.raises(AlconError, match="not found"):
        map_tools.convert(tmp_path / "none.png", tmp_path / "b.yaml", resolution=0.1)
    with pytest.raises(AlconError, match="does not exist"):
        map_tools.convert(tmp_path / "a.yaml", tmp_path / "no" / "b.png")
    (tmp_path / "bad.png").write_bytes(b"not an image")
    with pytest.raises(AlconError, match="bad.png"):
        map_tools.convert(tmp_path / "bad.png", tmp_path / "b.yaml", resolution=0.1)


def test_cli_convert(tmp_path, capsys):
    write_ros_map(small_map(), tmp_path / "a.yaml")
    assert main(["maps", "convert", str(tmp_path / "a.yaml"), str(tmp_path / "a.png")]) == 0
    out = capsys.readouterr().out
    assert "a.png" in out and "--resolution 0.05" in out
    assert main(["maps", "convert", str(tmp_path / "a.png"), str(tmp_path / "c.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--resolution" in err and len(err.splitlines()) == 1
    assert main(["maps", "convert", str(tmp_path / "a.png"), str(tmp_path / "c.yaml"), "--resolution", "0.05", "--mode", "trinary"]) == 0


# ----------------------------------------------------------------------------------------- show


def test_map_info_of_a_plain_map(tmp_path):
    cells = np.full((10, 20), UNKNOWN, np.uint8)
    cells[1:9, 1:19] = OCCUPIED
    cells[2:8, 2:18] = FREE
    write_ros_map(grid_to_rosmap(Grid.from_cells(cells, 0.1)), tmp_path / "m.yaml")
    info = map_tools.map_info(str(tmp_path / "m.yaml"))
    assert info["size_cells"] == [20, 10] and info["size_m"] == pytest.approx([2.0, 1.0])
    assert info["free_m2"] == pytest.approx(6 * 16 * 0.01)
    assert info["occupied_m2"] == pytest.approx((8 * 18 - 6 * 16) * 0.01)
    assert info["unknown_m2"] == pytest.approx((200 - 8 * 18) * 0.01)
    # Robot centres keep >= 0.18 m from wall cell centres, i.e. 2 cells: rows 3-6, columns 3-16.
    assert info["traversable_m2"] == pytest.approx(4 * 14 * 0.01)
    assert info["rooms"] == [] and info["objects"] == []
    text = map_tools.format_info(info)
    assert "20 x 10 cells, 2.0 x 1.0 m" in text and "0.1 m/cell" in text and "radius 0.18 m" in text


def test_map_info_reports_the_planning_grid_too(tmp_path, capsys):
    # 8 x 8 cells of 0.05 m, all free but cell (0, 0) (occupied) and the top row (unknown). On the
    # 0.1 m planning grid: the corner cell is occupied (one occupied fine cell wins), the top row of
    # 0.1 m cells free (free fine cells and no occupied one), so 15 of 16 cells are free.
    cells = np.full((8, 8), FREE, np.uint8)
    cells[0, 0] = OCCUPIED
    cells[7, :] = UNKNOWN
    write_ros_map(grid_to_rosmap(Grid.from_cells(cells, 0.05)), tmp_path / "fine.yaml")
    info = map_tools.map_info(str(tmp_path / "fine.yaml"))
    assert info["resolution_m"] == 0.05 and info["size_cells"] == [8, 8]
    assert info["free_m2"] == pytest.approx(55 * 0.0025) and info["unknown_m2"] == pytest.approx(8 * 0.0025)
    plan = info["planning"]
    assert plan["resolution_m"] == 0.1 and plan["size_cells"] == [4, 4] and plan["size_m"] == pytest.approx([0.4, 0.4])
    assert plan["free_m2"] == pytest.approx(0.15) and plan["occupied_m2"] == pytest.approx(0.01) and plan["unknown_m2"] == 0.0
    coarse = map_tools.map_info(str(tmp_path / "fine.yaml"), planning_resolution_m=0.2)["planning"]
    assert coarse["size_cells"] == [2, 2] and coarse["occupied_m2"] == pytest.approx(0.04)
    assert "planning     0.1 m/cell: 4 x 4 cells; free " in map_tools.format_info(info)
    assert main(["maps", "show", str(tmp_path / "fine.yaml"), "--planning-resolution", "0.2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["planning"]["resolution_m"] == 0.2
    assert main(["maps", "show", str(tmp_path / "fine.yaml"), "--planning-resolution", "0"]) == 2
    assert "--planning-resolution" in capsys.readouterr().err


def test_map_info_of_a_procedural_home_lists_rooms_and_objects():
    info = map_tools.map_info("procedural:4")
    scene = Scene(open_workspace("procedural:4"))  # the simulator's traversable area
    ws = scene.workspace
    assert len(info["rooms"]) == len(ws.rooms) >= 4
    assert [o["label"] for o in info["objects"]] == [o.label for o in ws.objects]
    assert sum(r["area_m2"] for r in info["rooms"]) <= info["size_m"][0] * info["size_m"][1]
    assert info["traversable_m2"] == pytest.approx(scene.traversable.sum() * 0.01)
    text = map_tools.format_info(info)
    for r in ws.rooms:
        assert r.type in text


def test_cli_show(tmp_path, capsys):
    assert main(["maps", "show", "procedural:2"]) == 0
    assert "traversable" in capsys.readouterr().out
    assert main(["maps", "show", "procedural:2", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["name"] == "procedural:2" and info["resolution_m"] == 0.1
    write_png(tmp_path / "p.png", np.full((4, 6), 255))
    assert main(["maps", "show", str(tmp_path / "p.png"), "--resolution", "0.5"]) == 0
    assert "6 x 4 cells, 3.0 x 2.0 m" in capsys.readouterr().out
    assert main(["maps", "show", str(tmp_path / "p.png")]) == 2
    assert main(["maps", "show", str(tmp_path / "missing.yaml")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 2


def test_show_a_shared_apartment(shared_workspaces, capsys):
    yaml = sorted((shared_workspaces / "apartments").glob("*.yaml"))[0]
    doc = json.loads(yaml.with_name(yaml.stem + ".semantics.json").read_text())
    info = map_tools.map_info(str(yaml))
    assert [r["type"] for r in info["rooms"]] == [r["type"] for r in doc["rooms"]]
    assert [o["label"] for o in info["objects"]] == [o["label"] for o in doc["objects"]]
    furnished = map_tools.map_info(str(yaml), furnish_seed=0)
    assert furnished["furnished"] and len(furnished["objects"]) >= len(info["objects"])
