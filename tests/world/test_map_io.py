"""ROS map_server map I/O: hand-made images with hand-computed Nav2 values."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageFile

from alcon.errors import AlconError
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.map_io import RosMap, grid_to_rosmap, read_ros_map, rosmap_to_grid, trinary_cells, trinary_masks, write_ros_map

# Image rows as stored in the file: row 0 is the top of the map (max y).
TOP = [254, 0, 205, 50]
BOTTOM = [128, 255, 1, 100]
PGM = b"P5\n# made by hand\n# a second comment\n4 2\n255\n" + bytes(TOP + BOTTOM)


def write_yaml(path: Path, **overrides: object) -> Path:
    keys: dict[str, object] = {
        "image": "m.pgm",
        "resolution": 0.05,
        "origin": "[-1.0, 2.5, 0.0]",
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    keys.update(overrides)
    text = "".join(f"{k}: {v}\n" for k, v in keys.items() if v is not None)
    path.write_text(text)
    return path


def image_mode(path: Path) -> str:
    with Image.open(path) as im:
        return im.mode


@pytest.fixture
def pgm_map(tmp_path: Path) -> Path:
    (tmp_path / "m.pgm").write_bytes(PGM)
    return write_yaml(tmp_path / "m.yaml")


# ------------------------------------------------------------------------------------------------
# Reading: modes, negate, row order


def test_trinary_values_and_row_flip(pgm_map: Path) -> None:
    m = read_ros_map(pgm_map)
    # p = (255 - v) / 255: 254 → 0.004 free; 0 → 1 occ; 205 → 0.19608 (not < 0.196) unknown;
    # 50 → 0.804 occ; 128 → 0.498 unknown; 255 → 0 free; 1 → 0.996 occ; 100 → 0.608 unknown.
    assert m.data.dtype == np.int8
    assert m.data.shape == (2, 4)
    assert m.data.tolist() == [[-1, 0, 100, -1], [0, 100, -1, 100]]  # data row 0 = image bottom row
    assert m.resolution == 0.05
    assert m.origin == (-1.0, 2.5, 0.0)
    assert (m.mode, m.negate, m.occupied_thresh, m.free_thresh) == ("trinary", 0, 0.65, 0.196)


def test_scale_values(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    m = read_ros_map(write_yaml(tmp_path / "m.yaml", mode="scale"))
    # 128: p = 127/255 = 0.498039; (0.498039 - 0.196) / 0.454 = 0.66528 → rint(66.53) = 67.
    # 100: p = 155/255 = 0.607843; (0.607843 - 0.196) / 0.454 = 0.90714 → 91.
    # 205: p = 0.196078 >= 0.196 → rint(0.017) = 0 (scale mode makes it free, not unknown).
    assert m.mode == "scale"
    assert m.data.tolist() == [[67, 0, 100, 91], [0, 100, 0, 100]]


def test_raw_values_ignore_negate(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    expected = [[-1, -1, 1, 100], [-1, 0, -1, 50]]  # Nav2: grey if 0..100, else -1
    assert read_ros_map(write_yaml(tmp_path / "m.yaml", mode="raw")).data.tolist() == expected
    assert read_ros_map(write_yaml(tmp_path / "m.yaml", mode="raw", negate=1)).data.tolist() == expected


def test_negate_flips(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    m = read_ros_map(write_yaml(tmp_path / "m.yaml", negate=1))
    # p = v / 255: 254 → occ; 0 → free; 205 → 0.804 occ; 50 → 0.19608 unknown;
    # 128 → 0.502 unknown; 255 → occ; 1 → 0.004 free; 100 → 0.392 unknown.
    assert m.negate == 1
    assert m.data.tolist() == [[-1, 100, 0, -1], [100, 0, 100, -1]]


def test_negate_as_bool_and_mode_case(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    assert read_ros_map(write_yaml(tmp_path / "m.yaml", negate="true")).negate == 1
    assert read_ros_map(write_yaml(tmp_path / "m.yaml", mode="Trinary")).mode == "trinary"


def test_image_path_relative_to_yaml_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "m.pgm").write_bytes(PGM)
    yaml_path = write_yaml(tmp_path / "maps" / "m.yaml")
    monkeypatch.chdir(tmp_path)
    assert read_ros_map("maps/m.yaml").data.shape == (2, 4)
    absolute = write_yaml(tmp_path / "abs.yaml", image=str(yaml_path.parent / "m.pgm"))
    assert read_ros_map(absolute).data.shape == (2, 4)


def test_rgb_png_channels_averaged(tmp_path: Path) -> None:
    rgb = np.array([[[255, 0, 0], [200, 210, 220]], [[100, 200, 255], [254, 254, 254]]], np.uint8)
    Image.fromarray(rgb).save(tmp_path / "c.png")
    m = read_ros_map(write_yaml(tmp_path / "c.yaml", image="c.png"))
    # means 85 → p 0.667 occ; 210 → 0.176 free; 185 → 0.275 unknown; 254 → free
    assert m.data.tolist() == [[-1, 0], [100, 0]]


def test_alpha_averaged_in_trinary_and_unknown_in_scale(tmp_path: Path) -> None:
    rgba = np.array([[[254, 254, 254, 0], [254, 254, 254, 255], [0, 0, 0, 128]]], np.uint8)
    Image.fromarray(rgba).save(tmp_path / "a.png")
    # Trinary (Nav2 and ROS 1 "preserve existing behaviour"): alpha joins the mean.
    # (3*254 + 0)/4 = 190.5 → p 0.253 unknown; 254.25 → free; 32 → p 0.875 occ.
    m = read_ros_map(write_yaml(tmp_path / "a.yaml", image="a.png"))
    assert m.data.tolist() == [[-1, 0, 100]]
    # Scale: any pixel not fully opaque is unknown; alpha is left out of the mean.
    m = read_ros_map(write_yaml(tmp_path / "a.yaml", image="a.png", mode="scale"))
    assert m.data.tolist() == [[-1, 0, -1]]
    # Raw: alpha is ignored.
    m = read_ros_map(write_yaml(tmp_path / "a.yaml", image="a.png", mode="raw"))
    assert m.data.tolist() == [[-1, -1, 0]]


def test_grey_alpha_png_counts_grey_three_times(tmp_path: Path) -> None:
    la = np.array([[[0, 255], [200, 0]]], np.uint8)
    Image.fromarray(la).save(tmp_path / "la.png")
    assert image_mode(tmp_path / "la.png") == "LA"
    # (0+0+0+255)/4 = 63.75 → p 0.75 occ; (600 + 0)/4 = 150 → p 0.41 unknown
    assert read_ros_map(write_yaml(tmp_path / "la.yaml", image="la.png")).data.tolist() == [[100, -1]]


def test_bmp_grey_and_rgb(tmp_path: Path) -> None:
    grey = np.array([TOP, BOTTOM], np.uint8)
    Image.fromarray(grey).save(tmp_path / "g.bmp")
    assert read_ros_map(write_yaml(tmp_path / "g.yaml", image="g.bmp")).data.tolist() == [
        [-1, 0, 100, -1],
        [0, 100, -1, 100],
    ]
    Image.fromarray(np.dstack([grey] * 3)).save(tmp_path / "c.bmp")
    assert read_ros_map(write_yaml(tmp_path / "c.yaml", image="c.bmp")).data.tolist() == [
        [-1, 0, 100, -1],
        [0, 100, -1, 100],
    ]


def test_palette_png(tmp_path: Path) -> None:
    im = Image.fromarray(np.array([[0, 254, 205]], np.uint8)).convert("P")
    im.save(tmp_path / "p.png")
    assert image_mode(tmp_path / "p.png") == "P"
    assert read_ros_map(write_yaml(tmp_path / "p.yaml", image="p.png")).data.tolist() == [[100, 0, -1]]


def test_sixteen_bit_png(tmp_path: Path) -> None:
    Image.fromarray(np.array([[0, 65535, 50000]], np.uint16)).save(tmp_path / "w.png")
    # shade = v / 65535: 0 → occ; 1 → free; 50000 → p 0.237 unknown
    assert read_ros_map(write_yaml(tmp_path / "w.yaml", image="w.png")).data.tolist() == [[100, 0, -1]]


def test_big_grey_image_matches_per_pixel_rule(tmp_path: Path) -> None:
    """The 256-level lookup used for large 8-bit images gives the per-pixel Nav2 values."""
    levels = np.tile(np.arange(256, dtype=np.uint8), (4, 1))  # 1024 pixels: lookup path
    Image.fromarray(levels).save(tmp_path / "big.png")
    for mode in ("trinary", "scale", "raw"):
        big = read_ros_map(write_yaml(tmp_path / "big.yaml", image="big.png", mode=mode)).data[0]
        for v in (0, 1, 50, 100, 101, 128, 204, 205, 254, 255):
            Image.fromarray(np.array([[v]], np.uint8)).save(tmp_path / "one.png")
            one = read_ros_map(write_yaml(tmp_path / "one.yaml", image="one.png", mode=mode)).data
            assert big[v] == one[0, 0], (mode, v)


# ------------------------------------------------------------------------------------------------
# Reading: refusals name the file


def assert_refused(path: Path, *words: str) -> AlconError:
    with pytest.raises(AlconError) as info:
        read_ros_map(path)
    message = str(info.value)
    assert path.name in message
    for word in words:
        assert word in message
    return info.value


def test_missing_yaml(tmp_path: Path) -> None:
    assert_refused(tmp_path / "nope.yaml", "not found")


def test_malformed_yaml(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("image: [unclosed\nresolution: 0.1\n")
    assert_refused(path, "malformed YAML")
    path.write_text("- just\n- a list\n")
    assert_refused(path, "malformed")


@pytest.mark.parametrize("key", ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"])
def test_missing_required_key(tmp_path: Path, key: str) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    assert_refused(write_yaml(tmp_path / "m.yaml", **{key: None}), key)


@pytest.mark.parametrize("value", ["0", "-0.1", "abc", "[0.1]", "true", ".nan"])
def test_bad_resolution(tmp_path: Path, value: str) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    assert_refused(write_yaml(tmp_path / "m.yaml", resolution=value), "resolution")


def test_resolution_as_exponent_string(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    # PyYAML reads "5e-2" as a string; yaml-cpp (Nav2) reads it as 0.05.
    assert read_ros_map(write_yaml(tmp_path / "m.yaml", resolution="5e-2")).resolution == 0.05


@pytest.mark.parametrize("value", ["[0.0, 0.0]", "[0, 0, 0, 0]", "0.0", "[0, x, 0]", "[0, .inf, 0]"])
def test_bad_origin(tmp_path: Path, value: str) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    assert_refused(write_yaml(tmp_path / "m.yaml", origin=value), "origin")


def test_unknown_mode(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    assert_refused(write_yaml(tmp_path / "m.yaml", mode="fancy"), "mode", "fancy")


@pytest.mark.parametrize(("free", "occ"), [(0.7, 0.65), (0.65, 0.65), (-0.1, 0.65), (0.2, 1.5)])
def test_bad_thresholds(tmp_path: Path, free: float, occ: float) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    assert_refused(write_yaml(tmp_path / "m.yaml", free_thresh=free, occupied_thresh=occ), "thresh")


def test_bad_negate(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    assert_refused(write_yaml(tmp_path / "m.yaml", negate="maybe"), "negate")


def test_image_file_missing(tmp_path: Path) -> None:
    yaml_path = write_yaml(tmp_path / "m.yaml", image="gone.pgm")
    err = assert_refused(yaml_path)
    assert "gone.pgm" in str(err) and "not found" in str(err)


@pytest.mark.parametrize("load_truncated", [False, True])
def test_truncated_pgm_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, load_truncated: bool) -> None:
    monkeypatch.setattr(ImageFile, "LOAD_TRUNCATED_IMAGES", load_truncated)
    (tmp_path / "m.pgm").write_bytes(PGM[:-3])  # header says 4x2, 5 bytes follow
    with pytest.raises(AlconError, match=r"m\.pgm.*truncated"):
        read_ros_map(write_yaml(tmp_path / "m.yaml"))


def test_corrupt_images_refused(tmp_path: Path) -> None:
    (tmp_path / "junk.png").write_bytes(b"this is not an image at all")
    with pytest.raises(AlconError, match=r"junk.png"):
        read_ros_map(write_yaml(tmp_path / "j.yaml", image="junk.png"))
    Image.fromarray(np.zeros((40, 40), np.uint8)).save(tmp_path / "cut.png")
    data = (tmp_path / "cut.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(AlconError, match=r"cut.png"):
        read_ros_map(write_yaml(tmp_path / "c.yaml", image="cut.png"))
    (tmp_path / "hdr.pgm").write_bytes(b"P5\n4 x\n255\n" + bytes(8))
    with pytest.raises(AlconError, match=r"hdr.pgm"):
        read_ros_map(write_yaml(tmp_path / "h.yaml", image="hdr.pgm"))


# ------------------------------------------------------------------------------------------------
# Writing


def test_write_trinary_exact_bytes(tmp_path: Path) -> None:
    data = np.array([[0, 100, -1, 20], [21, 64, 65, 101 - 128]], np.int8)  # row 0 = bottom
    m = RosMap(data, 0.05, (-1.0, 2.5, 0.0))
    write_ros_map(m, tmp_path / "out.yaml")
    # map_saver trinary: <= rint(19.6) = 20 → 254; >= 65 → 0; 21..64 and < 0 → 205; image top first.
    expected = b"P5\n# CREATOR: alcon\n4 2\n255\n" + bytes([205, 205, 0, 205, 254, 0, 205, 254])
    assert (tmp_path / "out.pgm").read_bytes() == expected
    assert (tmp_path / "out.yaml").read_text() == (
        "image: out.pgm\nresolution: 0.05\norigin: [-1.0, 2.5, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    assert sorted(os.listdir(tmp_path)) == ["out.pgm", "out.yaml"]


def test_trinary_round_trip_reproduces_pixels(pgm_map: Path, tmp_path: Path) -> None:
    three = np.array([[254, 0, 205], [205, 254, 0]], np.uint8)
    (tmp_path / "t.pgm").write_bytes(b"P5\n# x\n3 2\n255\n" + three.tobytes())
    m = read_ros_map(write_yaml(tmp_path / "t.yaml", image="t.pgm"))
    write_ros_map(m, tmp_path / "again.yaml")
    assert (tmp_path / "again.pgm").read_bytes().endswith(three.tobytes())
    assert np.array_equal(read_ros_map(tmp_path / "again.yaml").data, m.data)


def test_write_raw(tmp_path: Path) -> None:
    data = np.array([[0, 37, 100, -1]], np.int8)
    write_ros_map(RosMap(data, 0.1, (0.0, 0.0, 0.0)), tmp_path / "r.yaml", mode="raw")
    assert (tmp_path / "r.pgm").read_bytes().endswith(bytes([0, 37, 100, 255]))
    assert (tmp_path / "r.yaml").read_text().endswith("free_thresh: 0.196\nmode: raw\n")
    assert read_ros_map(tmp_path / "r.yaml").data.tolist() == data.tolist()


def test_write_scale_round_trips_every_value(tmp_path: Path) -> None:
    data = np.arange(-1, 101, dtype=np.int8).reshape(6, 17)
    m = RosMap(data, 0.1, (0.0, 0.0, 0.0), occupied_thresh=0.7, free_thresh=0.1)
    write_ros_map(m, tmp_path / "s.yaml", mode="scale")
    assert sorted(os.listdir(tmp_path)) == ["s.png", "s.yaml"]
    assert "image: s.png\n" in (tmp_path / "s.yaml").read_text()
    back = read_ros_map(tmp_path / "s.yaml")
    assert back.mode == "scale" and (back.occupied_thresh, back.free_thresh) == (0.7, 0.1)
    assert np.array_equal(back.data, data)
    with Image.open(tmp_path / "s.png") as im:
        rgba = np.asarray(im)
    assert rgba[-1, 0].tolist()[3] == 0  # value -1 (data row 0, col 0) is transparent
    assert rgba[-1, 1].tolist() == [255, 255, 255, 255]  # 0 → white, as map_saver
    assert rgba[0, -1].tolist() == [0, 0, 0, 255]  # 100 → black


def test_write_scale_unrepresentable_leaves_nothing(tmp_path: Path) -> None:
    data = np.array([[0, 50, 100]], np.int8)
    m = RosMap(data, 0.1, (0.0, 0.0, 0.0), occupied_thresh=0.51, free_thresh=0.5)
    with pytest.raises(AlconError, match=r"n.yaml.*scale"):
        write_ros_map(m, tmp_path / "n.yaml", mode="scale")
    assert os.listdir(tmp_path) == []


def test_write_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    m = RosMap(np.zeros((2, 2), np.int8), 0.1, (0.0, 0.0, 0.0))
    write_ros_map(m, tmp_path / "a.yaml")
    before = {p: (tmp_path / p).read_bytes() for p in os.listdir(tmp_path)}
    real_replace = os.replace
    calls: list[object] = []

    def flaky(src: object, dst: object) -> None:
        calls.append(dst)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        real_replace(src, dst)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "replace", flaky)
    changed = RosMap(np.full((2, 2), 100, np.int8), 0.2, (0.0, 0.0, 0.0))
    with pytest.raises(AlconError, match=r"a.yaml.*cannot write"):
        write_ros_map(changed, tmp_path / "a.yaml")
    assert sorted(os.listdir(tmp_path)) == sorted(before)  # no temporary files left behind
    assert (tmp_path / "a.yaml").read_bytes() == before["a.yaml"]


def test_write_refusals(tmp_path: Path) -> None:
    m = RosMap(np.zeros((2, 2), np.int8), 0.1, (0.0, 0.0, 0.0))
    with pytest.raises(AlconError, match=r"missing.*folder does not exist"):
        write_ros_map(m, tmp_path / "missing" / "x.yaml")
    with pytest.raises(AlconError, match=r"x.txt"):
        write_ros_map(m, tmp_path / "x.txt")
    with pytest.raises(AlconError, match=r"x.yaml.*mode"):
        write_ros_map(m, tmp_path / "x.yaml", mode="fancy")


def test_rosmap_checks_its_fields() -> None:
    with pytest.raises(AlconError, match="2-D"):
        RosMap(np.zeros(3, np.int8), 0.1, (0.0, 0.0, 0.0))
    with pytest.raises(AlconError, match=r"fit int8 .*found 300\.\.300"):
        RosMap(np.array([[300]]), 0.1, (0.0, 0.0, 0.0))
    with pytest.raises(AlconError, match="mode"):
        RosMap(np.zeros((1, 1), np.int8), 0.1, (0.0, 0.0, 0.0), mode="fancy")
    m = RosMap(np.array([[1, -1]]), 1, (0, 0, 0))
    assert m.data.dtype == np.int8 and m.resolution == 1.0 and m.origin == (0.0, 0.0, 0.0)


# ------------------------------------------------------------------------------------------------
# Grid conversion


def test_rosmap_to_grid_thresholds() -> None:
    data = np.array([[0, 20, 21, 64, 65, 100, -1, -128]], np.int8)
    grid = rosmap_to_grid(RosMap(data, 0.05, (1.0, -2.0, 0.0)))
    assert grid.cells.tolist() == [[FREE, FREE, UNKNOWN, UNKNOWN, OCCUPIED, OCCUPIED, UNKNOWN, UNKNOWN]]
    assert grid.resolution_m == 0.05 and grid.frame.origin_xy == (1.0, -2.0)
    assert grid.cells.dtype == np.uint8


def test_grid_rows_keep_ros_order(pgm_map: Path) -> None:
    grid = rosmap_to_grid(read_ros_map(pgm_map))
    # data row 0 = image bottom row [128, 255, 1, 100] = unknown, free, occupied, unknown
    assert grid.cells[0].tolist() == [UNKNOWN, FREE, OCCUPIED, UNKNOWN]
    # world point in the image's top-left pixel (254 → free) lies in grid cell (1, 0)
    x, y = -1.0 + 0.025, 2.5 + 2 * 0.05 - 0.025
    assert grid.world_to_cell([x, y]).tolist() == [1, 0]
    assert grid.cells[1, 0] == FREE


def test_rotated_origin_refused(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(PGM)
    path = write_yaml(tmp_path / "rot.yaml", origin="[0.0, 0.0, 0.5]")
    m = read_ros_map(path)
    assert m.origin[2] == 0.5
    with pytest.raises(AlconError, match=r"rot\.yaml.*origin yaw != 0 is not supported"):
        rosmap_to_grid(m, source=path)


def test_grid_to_rosmap_and_back() -> None:
    cells = np.array([[FREE, OCCUPIED], [UNKNOWN, FREE]], np.uint8)
    m = grid_to_rosmap(Grid.from_cells(cells, 0.1, (2.0, 3.0)))
    assert m.data.tolist() == [[0, 100], [-1, 0]]
    assert (m.origin, m.negate, m.occupied_thresh, m.free_thresh, m.mode) == (
        (2.0, 3.0, 0.0),
        0,
        0.65,
        0.196,
        "trinary",
    )
    assert np.array_equal(rosmap_to_grid(m).cells, cells)
    with pytest.raises(ValueError):
        grid_to_rosmap(Grid.from_cells([[3]]))


def test_the_trinary_rule_has_one_home() -> None:
    # 0.65 / 0.196: occupied >= 65, free <= rint(19.6) = 20; outside 0..100 unknown.
    data = np.array([[0, 20, 21, 64, 65, 100, 101, -1, -128]], np.int8)
    occupied, free = trinary_masks(data, 0.65, 0.196)
    assert np.flatnonzero(occupied).tolist() == [4, 5] and np.flatnonzero(free).tolist() == [0, 1]
    # Free wins where both hold (occupied >= 30, free <= 60); a threshold past int8 (150) holds no value.
    occupied, free = trinary_masks(np.array([10, 30, 60, 61], np.int8), 0.3, 0.6)
    assert occupied.tolist() == [False, False, False, True] and free.tolist() == [True, True, True, False]
    assert not trinary_masks(np.array([100, 127], np.int8), 1.5, 0.0)[0].any()
    assert trinary_cells(data, 0.65, 0.196).tolist() == rosmap_to_grid(RosMap(data, 0.1, (0.0, 0.0, 0.0))).cells.tolist()
