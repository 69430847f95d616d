"""ROS map_server maps (YAML + image) in and out, and conversion to :class:`~alcon.world.grid.Grid`.

Reading mirrors Nav2 ``nav2_map_server`` (``map_io.cpp``: ``loadMapYaml`` + ``loadMapFromFile``);
writing mirrors Nav2's map_saver (``tryWriteMapToFile``) for the trinary and raw modes. Where
ROS 1 ``map_server`` and Nav2 differ (scale rounding, raw mode, ``negate`` in raw mode), Nav2
wins. The YAML is read with ``yaml.safe_load``, images with Pillow (SPEC §2, §13).
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from alcon._io import atomic_write_files
from alcon.errors import AlconError
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid

MODES: tuple[str, ...] = ("trinary", "scale", "raw")
"""Map modes of map_server's YAML ``mode`` key."""

OCC_FREE: int = 0
OCC_OCCUPIED: int = 100
OCC_UNKNOWN: int = -1

DEFAULT_OCCUPIED_THRESH: float = 0.65
DEFAULT_FREE_THRESH: float = 0.196
"""Thresholds of the shared maps (data README §1.1), used by :func:`grid_to_rosmap`."""

INT8_FIX: str = "convert it first, e.g. np.where(p < 0, -1, np.rint(100 * p)).astype(np.int8) for probabilities p (-1 unknown)"
"""How to make occupancy data of floats, the fix every refusal of them names."""

_REQUIRED_KEYS: tuple[str, ...] = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")

_PGM_FREE, _PGM_OCCUPIED, _PGM_UNKNOWN = 254, 0, 205


@dataclass(frozen=True, eq=False)
class RosMap:
    """An occupancy map as map_server publishes it (``nav_msgs/OccupancyGrid``) plus its YAML facts."""

    data: NDArray[np.int8]
    """(height, width) occupancy, row 0 = bottom row (min y): -1 unknown, 0..100 occupancy."""
    resolution: float
    """Cell edge length in metres."""
    origin: tuple[float, float, float]
    """Pose (x m, y m, yaw rad) of the lower-left corner of cell (0, 0)."""
    mode: str = "trinary"
    """How the image was (or is to be) interpreted: ``"trinary"``, ``"scale"`` or ``"raw"``."""
    negate: int = 0
    """1 when black means free in the image (map_server ``negate``), else 0."""
    occupied_thresh: float = DEFAULT_OCCUPIED_THRESH
    """Pixels with occupancy probability above this are occupied (100)."""
    free_thresh: float = DEFAULT_FREE_THRESH
    """Pixels with occupancy probability below this are free (0)."""

    def __post_init__(self) -> None:
        arr = np.asarray(self.data)
        if arr.ndim != 2:
            raise AlconError(f"RosMap data must be 2-D (height, width), got shape {arr.shape}")
        if arr.dtype != np.int8:
            if arr.dtype.kind not in "iub":
                raise AlconError(f"RosMap data must be int8 occupancy (-1 unknown, 0..100), got {arr.dtype}: {INT8_FIX}")
            if arr.size and (arr.min() < -128 or arr.max() > 127):
                raise AlconError(f"RosMap data must fit int8 (-1 unknown, 0..100), found {arr.min()}..{arr.max()}")
            arr = arr.astype(np.int8)
        if len(self.origin) != 3:
            raise AlconError(f"RosMap origin must be (x, y, yaw), got {self.origin!r}")
        if self.mode not in MODES:
            raise AlconError(f"RosMap mode must be one of {MODES}, got {self.mode!r}")
        object.__setattr__(self, "data", np.ascontiguousarray(arr))
        object.__setattr__(self, "origin", tuple(float(v) for v in self.origin))
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "negate", 1 if self.negate else 0)

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])


# --------------------------------------------------------------------------------------------------
# Reading


def _short(value: Any, limit: int = 40) -> str:
    """``repr(value)``, cut to ``limit`` characters (a 400-digit int is not a readable message)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _number(value: Any, key: str, source: Path) -> float:
    """A finite float from a YAML value; numeric strings count, as yaml-cpp's ``as<double>``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise AlconError(f"'{key}' must be a number, got {_short(value)}", source=source)
    try:
        out = float(value)
    except (ValueError, OverflowError):  # OverflowError: an int too large for a float
        raise AlconError(f"'{key}' must be a finite number, got {_short(value)}", source=source) from None
    if not math.isfinite(out):
        raise AlconError(f"'{key}' must be finite, got {_short(value)}", source=source)
    return out


def _negate(value: Any, source: Path) -> int:
    """Nav2 reads ``negate`` as an int, else as a bool; any non-zero int means negate."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int):
        return 1 if value else 0
    if isinstance(value, str):
        text = value.strip().lower()
        if text in ("true", "yes", "on"):
            return 1
        if text in ("false", "no", "off"):
            return 0
        try:
            return 1 if int(text) else 0
        except ValueError:
            pass
    raise AlconError(f"'negate' must be 0 or 1, got {value!r}", source=source)


def _is_file(path: Path, what: str) -> bool:
    """``path.is_file()``, with the OSErrors pathlib lets through (ENAMETOOLONG, EACCES) refused."""
    try:
        return path.is_file()
    except OSError as exc:
        raise AlconError(f"cannot open {what} ({exc.strerror or exc.__class__.__name__})", source=path) from None


def _read_yaml(path: Path) -> dict[str, Any]:
    if not _is_file(path, "map YAML"):
        raise AlconError("map YAML file not found" if not path.exists() else "not a file", source=path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise AlconError(f"malformed YAML{where}", source=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise AlconError(f"cannot read map YAML ({exc.__class__.__name__})", source=path) from None
    except RecursionError:
        raise AlconError("malformed YAML: nested too deeply", source=path) from None
    except ValueError as exc:  # PyYAML's int() of a number with more than 4300 digits
        raise AlconError(f"malformed YAML: {str(exc)[:60]}", source=path) from None
    if not isinstance(doc, dict):
        raise AlconError("malformed map YAML: expected a mapping of keys", source=path)
    return doc


def _check_pnm_length(path: Path, raw: bytes) -> None:
    """Refuse a binary PGM/PPM with fewer pixel bytes than its header promises.

    Pillow already refuses that unless ``ImageFile.LOAD_TRUNCATED_IMAGES`` is set, in which case
    it pads; this check keeps the refusal whatever that global says.
    """
    if raw[:2] not in (b"P5", b"P6"):
        return
    tokens: list[bytes] = []
    i, n = 2, len(raw)
    while len(tokens) < 3 and i < n:
        ch = raw[i : i + 1]
        if ch.isspace():
            i += 1
        elif ch == b"#":
            end = raw.find(b"\n", i)
            i = n if end < 0 else end + 1
        else:
            j = i
            while j < n and not raw[j : j + 1].isspace() and raw[j : j + 1] != b"#":
                j += 1
            tokens.append(raw[i:j])
            i = j
    if len(tokens) < 3 or not all(t.isdigit() for t in tokens):
        raise AlconError("corrupt PGM header", source=path)
    width, height, maxval = (int(t) for t in tokens)
    channels = 1 if raw[:2] == b"P5" else 3
    need = width * height * channels * (1 if maxval < 256 else 2)
    have = n - (i + 1)  # one whitespace byte ends the header
    if have < need:
        raise AlconError(
            f"truncated image: header says {width}x{height}, needs {need} pixel bytes, has {max(have, 0)}",
            source=path,
        )


def _read_pixels(path: Path, yaml_path: Path) -> tuple[NDArray[Any], NDArray[Any] | None, float]:
    """Colour channels ``(h, w, k)``, alpha ``(h, w)`` or None, and the full-scale value."""
    if not _is_file(path, "map image"):
        raise AlconError(f"map image file not found (the image of {yaml_path.name})", source=path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise AlconError(f"cannot read map image ({exc.__class__.__name__})", source=path) from None
    _check_pnm_length(path, raw)
    try:
        with Image.open(io.BytesIO(raw)) as opened:
            opened.load()
            pic: Image.Image = opened
            mode = pic.mode
            if mode in ("I", "I;16", "I;16B", "I;16L", "I;16N"):
                arr16 = np.asarray(pic, dtype=np.int64)
                if arr16.size and (arr16.min() < 0 or arr16.max() > 65535):
                    raise AlconError(f"unsupported image mode {mode} with values outside 0..65535", source=path)
                return arr16[..., None], None, 65535.0
            if mode in ("1", "P", "PA", "La", "RGBa", "RGBX", "CMYK", "YCbCr", "LAB", "HSV"):
                has_alpha = mode in ("PA", "La", "RGBa") or "transparency" in pic.info
                pic = pic.convert("RGBA" if has_alpha else "RGB")
                mode = pic.mode
            elif mode not in ("L", "LA", "RGB", "RGBA"):
                raise AlconError(f"unsupported image mode {mode}", source=path)
            arr = np.asarray(pic)
    except AlconError:
        raise
    except (UnidentifiedImageError, Image.DecompressionBombError):
        raise AlconError("not a readable image (PGM, PNG or BMP expected)", source=path) from None
    except (OSError, SyntaxError, ValueError, EOFError) as exc:
        raise AlconError(f"corrupt or truncated image ({exc})", source=path) from None
    if arr.ndim == 2:
        arr = arr[..., None]
    if mode in ("LA", "RGBA"):
        return arr[..., :-1], arr[..., -1], 255.0
    return arr, None, 255.0


def _decode(
    colour: NDArray[Any],
    alpha: NDArray[Any] | None,
    full: float,
    mode: str,
    negate: int,
    occupied_thresh: float,
    free_thresh: float,
) -> NDArray[np.int8]:
    """Image-order occupancy values, as Nav2 ``loadMapFromFile`` computes them per pixel.

    shade = mean of R, G, B (plus alpha in trinary mode, "to preserve existing behaviour") / full;
    occ = shade if negate else 1 - shade. Trinary: occ > occupied → 100, occ < free → 0, else -1.
    Scale: not fully opaque → -1, then as trinary but in between → rint(100 (occ - free) /
    (occupied - free)). Raw: round(255 shade) if in 0..100 else -1 (negate is ignored, as in Nav2).
    """
    if colour.shape[-1] == 1 and alpha is None and full == 255.0 and colour.shape[0] * colour.shape[1] > 256:
        # 8-bit grey: decode the 256 levels once, then look every pixel up.
        levels = np.arange(256, dtype=np.float64)[:, None]
        lut = _decode(levels, None, full, mode, negate, occupied_thresh, free_thresh)
        return lut[colour[..., 0].astype(np.uint8)]
    colour = colour.astype(np.float64)
    alpha = None if alpha is None else alpha.astype(np.float64)
    if colour.shape[-1] == 1:  # grey: R = G = B
        total, count = colour[..., 0] * 3.0, 3
    else:
        total, count = colour.sum(axis=-1), colour.shape[-1]
    if mode == "trinary" and alpha is not None:
        total = total + alpha
        count += 1
    shade = total / count / full
    if mode == "raw":
        value = np.floor(shade * 255.0 + 0.5)  # std::round, values are >= 0
        return np.where((value >= 0) & (value <= 100), value, OCC_UNKNOWN).astype(np.int8)
    occ = shade if negate else 1.0 - shade
    if mode == "trinary":
        between: NDArray[np.float64] = np.full(occ.shape, float(OCC_UNKNOWN))
    else:
        between = np.rint((occ - free_thresh) / (occupied_thresh - free_thresh) * 100.0)
    out = np.where(occupied_thresh < occ, OCC_OCCUPIED, np.where(occ < free_thresh, OCC_FREE, between))
    if mode == "scale" and alpha is not None:
        out = np.where(alpha != full, OCC_UNKNOWN, out)
    return out.astype(np.int8)


def read_ros_map(path_to_yaml: str | Path) -> RosMap:
    """Read a map_server map: YAML plus a PGM, PNG or BMP image, as Nav2 ``map_server`` does.

    Required keys, as in Nav2 ``loadMapYaml``: ``image`` (relative to the YAML's folder unless
    absolute), ``resolution``, ``origin`` (3 numbers), ``negate``, ``occupied_thresh``,
    ``free_thresh``; ``mode`` is optional (default ``trinary``, case-insensitive). Other keys are
    ignored. Stricter than Nav2: ``resolution > 0`` and map_saver's threshold check
    ``0 <= free_thresh < occupied_thresh <= 1``. Image row 0 (top, max y) becomes the last data row.
    """
    path = Path(path_to_yaml)
    doc = _read_yaml(path)
    for key in _REQUIRED_KEYS:
        if key not in doc:
            raise AlconError(f"missing required key '{key}'", source=path)

    image = doc["image"]
    if not isinstance(image, str) or not image.strip():
        raise AlconError(f"'image' must be a file name, got {image!r}", source=path)
    resolution = _number(doc["resolution"], "resolution", path)
    if resolution <= 0:
        raise AlconError(f"'resolution' must be > 0, got {doc['resolution']!r}", source=path)
    origin_raw = doc["origin"]
    if not isinstance(origin_raw, (list, tuple)) or len(origin_raw) != 3:
        raise AlconError(f"'origin' must be [x, y, yaw], got {origin_raw!r}", source=path)
    origin = tuple(_number(v, "origin", path) for v in origin_raw)
    negate = _negate(doc["negate"], path)
    occupied_thresh = _number(doc["occupied_thresh"], "occupied_thresh", path)
    free_thresh = _number(doc["free_thresh"], "free_thresh", path)
    if not 0.0 <= free_thresh < occupied_thresh <= 1.0:
        raise AlconError(
            f"thresholds must satisfy 0 <= free_thresh < occupied_thresh <= 1, "
            f"got free_thresh={free_thresh}, occupied_thresh={occupied_thresh}",
            source=path,
        )
    mode_raw = doc.get("mode", "trinary")
    mode = mode_raw.strip().lower() if isinstance(mode_raw, str) else None
    if mode not in MODES:
        raise AlconError(f"unknown map mode {mode_raw!r} (trinary, scale or raw)", source=path)

    colour, alpha, full = _read_pixels(path.parent / image, path)
    if colour.shape[0] == 0 or colour.shape[1] == 0:
        raise AlconError("map image is empty", source=path.parent / image)
    values = _decode(colour, alpha, full, mode, negate, occupied_thresh, free_thresh)
    return RosMap(
        data=values[::-1],
        resolution=resolution,
        origin=(origin[0], origin[1], origin[2]),
        mode=mode,
        negate=negate,
        occupied_thresh=occupied_thresh,
        free_thresh=free_thresh,
    )


# --------------------------------------------------------------------------------------------------
# Writing


def trinary_masks(
    data: NDArray[np.integer[Any]], occupied_thresh: float, free_thresh: float
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Occupied and free cells of occupancy values, as map_saver's trinary mode classifies them
    (its ``free_thresh_int`` and ``occupied_thresh_int``): values outside 0..100 are unknown;
    ``<= rint(100 free_thresh)`` free; ``>= rint(100 occupied_thresh)`` occupied where not free
    (free wins where both hold); the rest unknown. The one home of the rule: the map files,
    :func:`rosmap_to_grid` and :mod:`alcon.world.occupancy` all classify with it."""
    v = np.asarray(data).astype(np.int16)  # thresholds above 1.27 reach past int8
    known = (v >= 0) & (v <= 100)
    free: NDArray[np.bool_] = known & (v <= int(np.rint(free_thresh * 100.0)))
    occupied: NDArray[np.bool_] = known & (v >= int(np.rint(occupied_thresh * 100.0))) & ~free
    return occupied, free


def trinary_cells(data: NDArray[np.integer[Any]], occupied_thresh: float, free_thresh: float) -> NDArray[np.uint8]:
    """FREE, OCCUPIED or UNKNOWN (:mod:`alcon.world.grid`) for each value (:func:`trinary_masks`)."""
    occupied, free = trinary_masks(data, occupied_thresh, free_thresh)
    cells = np.full(occupied.shape, UNKNOWN, dtype=np.uint8)
    cells[occupied] = OCCUPIED
    cells[free] = FREE
    return cells


def _encode_trinary(m: RosMap) -> NDArray[np.uint8]:
    """map_saver trinary: free (:func:`trinary_masks`) → 254, occupied → 0, the rest 205."""
    occupied, free = trinary_masks(m.data, m.occupied_thresh, m.free_thresh)
    out = np.full(occupied.shape, _PGM_UNKNOWN, dtype=np.uint8)
    out[occupied] = _PGM_OCCUPIED
    out[free] = _PGM_FREE
    return out


def _encode_raw(m: RosMap) -> NDArray[np.uint8]:
    """map_saver raw: the value itself as grey, 255 outside 0..100."""
    v = m.data.astype(np.int16)
    return np.where((v >= 0) & (v <= 100), v, 255).astype(np.uint8)


def _scale_lut(m: RosMap) -> NDArray[np.int16]:
    """Grey level per value 0..100 that Nav2's scale loader (negate 0) reads back to that value.

    Nav2's map_saver writes grey (100 - v)/100, which its own loader only reads back unchanged
    when the thresholds are 0 and 1; we keep its end points (0 → 255, 100 → 0) and pick, for each
    value in between, the grey level nearest the exact inverse that decodes to that value
    (-1 where none does).
    """
    greys = np.arange(256, dtype=np.float64)[:, None]
    decoded = _decode(greys, None, 255.0, "scale", 0, m.occupied_thresh, m.free_thresh).astype(np.int16)
    lut = np.full(101, -1, dtype=np.int16)
    for v in range(101):
        ok = np.flatnonzero(decoded == v)
        if len(ok):
            occ = m.free_thresh + v / 100.0 * (m.occupied_thresh - m.free_thresh)
            lut[v] = ok[np.argmin(np.abs(ok - 255.0 * (1.0 - occ)))]
    lut[0], lut[100] = 255, 0
    return lut


def _encode_scale(m: RosMap, source: Path) -> NDArray[np.uint8]:
    """RGBA pixels: known values opaque at :func:`_scale_lut` grey, others fully transparent."""
    lut = _scale_lut(m)
    v = m.data.astype(np.int16)
    known = (v >= 0) & (v <= 100)
    grey = np.where(known, lut[np.clip(v, 0, 100)], 0)
    bad = known & (grey < 0)
    if bad.any():
        missing = int(v[bad].min())
        raise AlconError(
            f"scale mode cannot store value {missing} with thresholds "
            f"{m.free_thresh}..{m.occupied_thresh} in 8-bit grey; use raw mode",
            source=source,
        )
    # Transparent cells get a grey between the thresholds, so ROS 1 map_server (which tests the
    # thresholds before alpha) reads them as unknown too.
    mid = round(255.0 * (1.0 - (m.free_thresh + m.occupied_thresh) / 2.0))
    grey = np.where(known, grey, mid).astype(np.uint8)
    alpha = np.where(known, 255, 0).astype(np.uint8)
    return np.dstack([grey, grey, grey, alpha])


def _yaml_float(x: float) -> str:
    """A float that YAML 1.1 (PyYAML) and yaml-cpp both read back as the same float."""
    text = repr(float(x))
    if "e" in text and "." not in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent if exponent[0] in '+-' else '+' + exponent}"
    return text


def _yaml_str(s: str) -> str:
    try:
        if yaml.safe_load(f"k: {s}") == {"k": s}:
            return s
    except yaml.YAMLError:
        pass
    return json.dumps(s)


def _map_yaml_text(m: RosMap, image_name: str, mode: str = "trinary") -> str:
    """The map YAML that :func:`write_ros_map` writes: the six keys of data README §1.1 in order,
    plus ``mode`` when it is not trinary."""
    lines = [
        f"image: {_yaml_str(image_name)}",
        f"resolution: {_yaml_float(m.resolution)}",
        f"origin: [{', '.join(_yaml_float(v) for v in m.origin)}]",
        "negate: 0",
        f"occupied_thresh: {_yaml_float(m.occupied_thresh)}",
        f"free_thresh: {_yaml_float(m.free_thresh)}",
    ]
    if mode != "trinary":
        lines.append(f"mode: {mode}")
    return "\n".join(lines) + "\n"


def _pgm_bytes(pixels: NDArray[np.uint8]) -> bytes:
    h, w = pixels.shape
    return b"P5\n# CREATOR: alcon\n%d %d\n255\n" % (w, h) + np.ascontiguousarray(pixels).tobytes()


def _png_bytes(pixels: NDArray[np.uint8]) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(pixels)).save(buf, format="PNG")
    return buf.getvalue()


def _write_atomic(files: list[tuple[Path, bytes]], source: Path) -> None:
    """Both files or neither (:func:`alcon._io.atomic_write_files`); a failure names the map."""
    try:
        atomic_write_files(files)
    except OSError as exc:
        raise AlconError(f"cannot write map ({exc.strerror or exc.__class__.__name__})", source=source) from None


def write_ros_map(map: RosMap, path_to_yaml: str | Path, mode: str = "trinary") -> None:
    """Write ``map`` as ``path_to_yaml`` plus its image, as Nav2's map_saver does.

    * trinary (map_saver): values outside 0..100 → 205, ``<= rint(100 free_thresh)`` → 254,
      ``>= rint(100 occupied_thresh)`` → 0, in between → 205; image ``<stem>.pgm``.
    * raw (map_saver): 0..100 written as that grey, others 255; image ``<stem>.pgm``.
    * scale: needs transparency for unknown cells, which PGM lacks (Nav2 warns and defaults to
      PNG), so the image is an RGBA ``<stem>.png``; grey levels are chosen so that Nav2's loader
      reads every value back unchanged (see :func:`_scale_lut`).

    The PGM is binary P5, maxval 255, with a ``# CREATOR: alcon`` comment. The YAML carries the
    map's resolution, origin and thresholds and ``negate: 0``. Both files are written to
    temporary names and renamed into place, so an error leaves no half-written file.
    """
    path = Path(path_to_yaml)
    mode = mode.lower()
    if mode not in MODES:
        raise AlconError(f"unknown map mode {mode!r} (trinary, scale or raw)", source=path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise AlconError("map file name must end in .yaml", source=path)
    if not path.parent.is_dir():
        raise AlconError("folder does not exist", source=path)
    image_path = path.with_name(path.stem + (".png" if mode == "scale" else ".pgm"))
    if mode == "scale":
        image_bytes = _png_bytes(_encode_scale(map, path)[::-1])
    else:
        grey = _encode_trinary(map) if mode == "trinary" else _encode_raw(map)
        image_bytes = _pgm_bytes(grey[::-1])
    text = _map_yaml_text(map, image_path.name, mode)
    _write_atomic([(image_path, image_bytes), (path, text.encode("utf-8"))], path)


# --------------------------------------------------------------------------------------------------
# Grid conversion


def rosmap_to_grid(m: RosMap, source: str | Path | None = None) -> Grid:
    """The trinary :class:`Grid` of a map, classified as map_saver's trinary mode does.

    Values outside 0..100 (unknown) → UNKNOWN; ``<= rint(100 free_thresh)`` → FREE;
    ``>= rint(100 occupied_thresh)`` → OCCUPIED; in between → UNKNOWN. For trinary data that is
    0 → FREE, 100 → OCCUPIED, -1 → UNKNOWN. Rows keep their order (row 0 = min y).
    ``source`` names the file in errors; a rotated origin is refused.
    """
    if m.origin[2] != 0.0:
        raise AlconError(f"origin yaw != 0 is not supported (yaw {m.origin[2]})", source=source)
    cells = trinary_cells(m.data, m.occupied_thresh, m.free_thresh)
    return Grid.from_cells(cells, m.resolution, (m.origin[0], m.origin[1]))


def grid_to_rosmap(grid: Grid) -> RosMap:
    """A trinary :class:`RosMap` of a grid: FREE → 0, OCCUPIED → 100, UNKNOWN → -1.

    Thresholds are the shared maps' 0.65 / 0.196, ``negate`` 0, yaw 0.
    """
    cells = np.asarray(grid.cells)
    if cells.size and int(cells.max()) > UNKNOWN:
        raise ValueError(f"grid cells must be FREE, OCCUPIED or UNKNOWN, found {int(cells.max())}")
    lut = np.empty(3, dtype=np.int8)
    lut[FREE], lut[OCCUPIED], lut[UNKNOWN] = OCC_FREE, OCC_OCCUPIED, OCC_UNKNOWN
    ox, oy = grid.frame.origin_xy
    return RosMap(data=lut[cells], resolution=grid.resolution_m, origin=(ox, oy, 0.0))
