"""``alcon maps show|convert|prior`` and :mod:`alcon.eval.maptools`."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from alcon.cli import main
from alcon.errors import AlconError
from alcon.eval import maptools
from alcon.eval.runner import RunConfig, episode_spec, scene_for
from alcon.sim.episodes import EpisodeConfig
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.map_io import RosMap, read_ros_map, rosmap_to_grid, write_ros_map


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
    maptools.convert(tmp_path / "a.yaml", tmp_path / "a.png")
    with Image.open(tmp_path / "a.png") as im:
        pixels = np.asarray(im)
    assert im.mode == "L" and set(np.unique(pixels)) <= {0, 128, 255}
    # PNG row 0 is the top (max y): the last data row.
    expected = np.where(m.data[::-1] == 0, 255, np.where(m.data[::-1] == 100, 0, 128))
    np.testing.assert_array_equal(pixels, expected)
    maptools.convert(tmp_path / "a.png", tmp_path / "b.yaml", resolution=0.05)
    back = read_ros_map(tmp_path / "b.yaml")
    np.testing.assert_array_equal(back.data, m.data)
    assert back.resolution == 0.05 and back.origin == (0.0, 0.0, 0.0)
    assert (tmp_path / "b.pgm").is_file()


@pytest.mark.parametrize("mode", ["scale", "raw"])
def test_scale_and_raw_round_trip_through_png(tmp_path, mode):
    m = small_map(values=(-1, 0, 13, 50, 87, 100))
    write_ros_map(m, tmp_path / "a.yaml", mode=mode)
    result = maptools.convert(tmp_path / "a.yaml", tmp_path / "a.png")
    assert result.mode == mode  # the input's mode by default
    maptools.convert(tmp_path / "a.png", tmp_path / "b.yaml", resolution=0.05, mode=mode)
    np.testing.assert_array_equal(read_ros_map(tmp_path / "b.yaml").data, m.data)


def test_yaml_to_yaml_changes_the_mode(tmp_path):
    m = small_map(values=(-1, 0, 40, 100))
    write_ros_map(m, tmp_path / "a.yaml", mode="raw")
    result = maptools.convert(tmp_path / "a.yaml", tmp_path / "b.yaml", mode="scale")
    assert [p.name for p in result.written] == ["b.yaml", "b.png"]
    back = read_ros_map(tmp_path / "b.yaml")
    assert back.mode == "scale" and back.origin == m.origin
    np.testing.assert_array_equal(back.data, m.data)


def test_png_input_convention(tmp_path):
    # black occupied, white free, mid-grey and ROS's 205 unknown; an RGB image is averaged.
    grey = np.array([[0, 255, 128, 205, 254, 60]], np.uint8)
    m = maptools.load_map(write_png(tmp_path / "g.png", grey), resolution=0.1)
    assert m.data.tolist() == [[100, 0, -1, -1, 0, 100]]
    rgb = np.zeros((1, 2, 3), np.uint8)
    rgb[0, 0] = (255, 255, 255)
    rgb[0, 1] = (255, 0, 0)  # mean 85: occupied
    m = maptools.load_map(write_png(tmp_path / "c.png", rgb, "RGB"), resolution=0.1)
    assert m.data.tolist() == [[0, 100]]
    grid = rosmap_to_grid(maptools.load_map(tmp_path / "g.png", resolution=0.1))
    assert grid.cells.tolist() == [[OCCUPIED, FREE, UNKNOWN, UNKNOWN, FREE, OCCUPIED]]


def test_convert_refusals(tmp_path):
    write_ros_map(small_map(), tmp_path / "a.yaml")
    png = write_png(tmp_path / "p.png", np.zeros((3, 3)))
    with pytest.raises(AlconError, match="--resolution"):
        maptools.convert(png, tmp_path / "b.yaml")
    with pytest.raises(AlconError, match="image input only"):
        maptools.convert(tmp_path / "a.yaml", tmp_path / "b.png", resolution=0.1)
    with pytest.raises(AlconError, match="> 0"):
        maptools.convert(png, tmp_path / "b.yaml", resolution=-1)
    with pytest.raises(AlconError, match="not a map"):
        maptools.convert(tmp_path / "a.yaml", tmp_path / "b.txt")
    with pytest.raises(AlconError, match="PNG"):
        maptools.convert(tmp_path / "a.yaml", tmp_path / "b.bmp")
    with pytest.raises(AlconError, match="same file"):
        maptools.convert(tmp_path / "a.yaml", tmp_path / "a.yaml")
    with pytest.raises(AlconError, match="not found"):
        maptools.convert(tmp_path / "none.png", tmp_path / "b.yaml", resolution=0.1)
    with pytest.raises(AlconError, match="does not exist"):
        maptools.convert(tmp_path / "a.yaml", tmp_path / "no" / "b.png")
    (tmp_path / "bad.png").write_bytes(b"not an image")
    with pytest.raises(AlconError, match="bad.png"):
        maptools.convert(tmp_path / "bad.png", tmp_path / "b.yaml", resolution=0.1)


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
    write_ros_map(maptools.grid_to_rosmap(Grid.from_cells(cells, 0.1)), tmp_path / "m.yaml")
    info = maptools.map_info(str(tmp_path / "m.yaml"))
    assert info["size_cells"] == [20, 10] and info["size_m"] == pytest.approx([2.0, 1.0])
    assert info["free_m2"] == pytest.approx(6 * 16 * 0.01)
    assert info["occupied_m2"] == pytest.approx((8 * 18 - 6 * 16) * 0.01)
    assert info["unknown_m2"] == pytest.approx((200 - 8 * 18) * 0.01)
    # Robot centres keep >= 0.18 m from wall cell centres, i.e. 2 cells: rows 3-6, columns 3-16.
    assert info["traversable_m2"] == pytest.approx(4 * 14 * 0.01)
    assert info["rooms"] == [] and info["objects"] == []
    text = maptools.format_info(info)
    assert "20 x 10 cells, 2.0 x 1.0 m" in text and "0.1 m/cell" in text


def test_map_info_of_a_procedural_home_lists_rooms_and_objects():
    info = maptools.map_info("procedural:4")
    scene = scene_for("procedural:4", 0)
    ws = scene.workspace
    assert len(info["rooms"]) == len(ws.rooms) >= 4
    assert [o["label"] for o in info["objects"]] == [o.label for o in ws.objects]
    assert sum(r["area_m2"] for r in info["rooms"]) <= info["size_m"][0] * info["size_m"][1]
    assert info["traversable_m2"] == pytest.approx(scene.traversable.sum() * 0.01)
    text = maptools.format_info(info)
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
    info = maptools.map_info(str(yaml))
    assert [r["type"] for r in info["rooms"]] == [r["type"] for r in doc["rooms"]]
    assert [o["label"] for o in info["objects"]] == [o["label"] for o in doc["objects"]]
    furnished = maptools.map_info(str(yaml), furnish_seed=0)
    assert furnished["furnished"] and len(furnished["objects"]) >= len(info["objects"])


# ----------------------------------------------------------------------------------------- prior


def test_write_prior_is_the_episodes_drifted_map(tmp_path):
    out = tmp_path / "prior.yaml"
    result = maptools.write_prior("procedural:3", 7, out, k_m=2.0, episode=1)
    assert out.is_file() and (tmp_path / "prior.pgm").is_file()
    spec = episode_spec(RunConfig(("procedural:3",), 7, EpisodeConfig(k_min_m=2.0, k_max_m=2.0)), 1)
    assert result.spec == spec and spec.targets[0].k_m == 2.0
    scene = scene_for("procedural:3", 0)
    back = rosmap_to_grid(read_ros_map(out))
    np.testing.assert_array_equal(back.cells, spec.prior(scene).grid.cells)
    assert back.frame.origin_xy == scene.grid.frame.origin_xy
    assert not np.array_equal(back.cells, scene.grid.cells)  # it is drifted
    assert "predicted" in result.describe() and "K 2.00 m" in result.describe()


def test_cli_prior(tmp_path, capsys):
    out = tmp_path / "p.yaml"
    assert main(["maps", "prior", "--workspace", "procedural:1", "--seed", "3", "--out", str(out), "--k", "1.5"]) == 0
    assert "K 1.50 m" in capsys.readouterr().out and out.is_file()
    assert main(["maps", "prior", "--workspace", "procedural:1", "--seed", "3", "--out", str(tmp_path / "p.pgm")]) == 2
    assert main(["maps", "prior", "--workspace", "procedural:1", "--seed", "3", "--out", str(out), "--k", "-1"]) == 2
    assert main(["maps", "prior", "--workspace", "procedural:x", "--seed", "3", "--out", str(out)]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 3 and all(e.startswith("alcon: error:") for e in errors)
