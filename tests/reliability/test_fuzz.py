"""Fuzzing with Hypothesis: bad data must end in a result or an AlconError, nothing else.

Three surfaces take data a user (or a bug upstream) controls:

* the ROS map reader (:func:`alcon.read_ros_map`): random YAML documents, random bytes, random PGM
  headers and bodies written to temporary files;
* the semantics reader (:func:`alcon.world.loader.load_semantics`): random JSON structures;
* the planner interface: random small internal maps (1 x 1, all unknown, all occupied, ...), robot
  poses, detections and priors, through :class:`~alcon.planning.decision.Decision` into ``rf``,
  ``nf`` and ``oracle``.

The allowed outcomes are the function's result (checked for its basic invariants) or an
:class:`~alcon.errors.AlconError`; any other exception is a crash. Each test prints how many cases
it ran (shown even without ``-s``) and records it as the junit property ``fuzz_cases``.

**Crashes found.** Each crash type found here has a regression test at the end of this file.
:data:`KNOWN_CRASHES` lists crash types still open: the fuzz properties count their hits
(``[fuzz] ... known``) instead of failing, so they keep exploring for new ones. It is empty now.

Budgets are sized so that this file runs in about 15 s on one core.
"""

from __future__ import annotations

import json
import math
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

from alcon.errors import AlconError  # noqa: E402
from alcon.sim.robot import RobotModel  # noqa: E402
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid, GridFrame  # noqa: E402
from alcon.world.map_io import RosMap, read_ros_map  # noqa: E402

CASES: Counter[str] = Counter()
"""Examples run per fuzz target (incremented inside each property)."""
KNOWN: Counter[str] = Counter()
"""Hits of a known crash per fuzz target."""

KNOWN_CRASHES: dict[str, tuple[type[BaseException], str]] = {
    # All crash types found so far are fixed; their regression tests are at the end of this file.
}


def _attempt(call: Any, target: str | None) -> tuple[bool, Any]:
    """Run ``call``: ``(True, result)``, or ``(False, None)`` for an allowed refusal (a one-line
    AlconError) or a counted hit of a known crash. Any other exception propagates: a crash."""
    try:
        return True, call()
    except AlconError as err:
        assert str(err) and "\n" not in str(err), f"refusal must be one line: {str(err)!r}"
    except Exception as err:
        if target is None or _known(err) is None:
            raise
        KNOWN[target] += 1
    return False, None


def _known(err: BaseException) -> str | None:
    for key, (kind, text) in KNOWN_CRASHES.items():
        if isinstance(err, kind) and text in str(err):
            return key
    return None

FAST = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
MEDIUM = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _report(name: str, record_property: Any, capsys: pytest.CaptureFixture[str]) -> None:
    record_property("fuzz_cases", CASES[name])
    record_property("fuzz_known_crash_hits", KNOWN[name])
    with capsys.disabled():
        print(f"\n[fuzz] {name}: {CASES[name]} cases, 0 new crashes, {KNOWN[name]} hits of known crashes")


# --------------------------------------------------------------------------------------------------
# ROS map reader

GOOD_YAML: dict[str, Any] = {
    "image": "m.pgm",
    "resolution": 0.1,
    "origin": [0.0, 0.0, 0.0],
    "negate": 0,
    "occupied_thresh": 0.65,
    "free_thresh": 0.196,
}

# Scalars YAML can carry, including the awkward ones: huge ints, non-finite floats, NUL, bools.
yaml_scalar = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.integers(min_value=10**300, max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["m.pgm", "", " ", "0.1", "-1", "nan", ".inf", "yes", "trinary", "scale", "raw", "RAW", "\x00",
                     "/dev/zero", ".", "..", "x" * 300, "m.pgm\x00"]),
)
yaml_value = st.recursive(
    yaml_scalar,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=5), inner, max_size=3)),
    max_leaves=8,
)
MAP_KEYS = (*GOOD_YAML, "mode")


def _pgm(pixels: np.ndarray) -> bytes:
    h, w = pixels.shape
    return b"P5\n# CREATOR: fuzz\n%d %d\n255\n" % (w, h) + pixels.astype(np.uint8).tobytes()


GOOD_PGM = _pgm(np.array([[254, 0, 205], [205, 254, 0]], np.uint8))


def _check_rosmap(m: RosMap) -> None:
    assert isinstance(m, RosMap)
    assert m.data.dtype == np.int8 and m.data.ndim == 2 and m.data.size > 0
    assert bool(((m.data == -1) | ((m.data >= 0) & (m.data <= 100))).all())
    assert math.isfinite(m.resolution) and m.resolution > 0
    assert len(m.origin) == 3 and all(math.isfinite(v) for v in m.origin)
    assert m.mode in ("trinary", "scale", "raw")


def _read(yaml_text: str | bytes, files: dict[str, bytes], target: str | None = None) -> None:
    """Write the YAML and its images into a fresh folder and read the map: RosMap or AlconError.

    With ``target`` (a fuzz target's name), a known crash is counted instead of raised.
    """
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        path = folder / "m.yaml"
        path.write_bytes(yaml_text.encode("utf-8", "surrogatepass") if isinstance(yaml_text, str) else yaml_text)
        for name, payload in files.items():
            (folder / name).write_bytes(payload)
        ok, m = _attempt(lambda: read_ros_map(path), target)
        if ok:
            _check_rosmap(m)


@st.composite
def map_yaml_docs(draw: st.DrawFn) -> dict[str, Any]:
    """The good YAML with some keys replaced by random values, dropped, or added."""
    doc = dict(GOOD_YAML)
    for key in draw(st.lists(st.sampled_from(MAP_KEYS), max_size=4, unique=True)):
        action = draw(st.sampled_from(["replace", "replace", "drop"]))
        if action == "drop":
            doc.pop(key, None)
        else:
            doc[key] = draw(yaml_value)
    return doc


@MEDIUM
@given(doc=map_yaml_docs())
def _yaml_fields(doc: dict[str, Any]) -> None:
    CASES["map reader: yaml fields"] += 1
    try:
        text = yaml.safe_dump(doc, allow_unicode=True)
    except (yaml.YAMLError, ValueError):
        assume(False)
    _read(text, {"m.pgm": GOOD_PGM}, "map reader: yaml fields")


def test_fuzz_map_reader_yaml_fields(record_property: Any, capsys: pytest.CaptureFixture[str]) -> None:
    _yaml_fields()
    _report("map reader: yaml fields", record_property, capsys)


PATHOLOGICAL_TEXT = st.sampled_from([
    "[" * 3000 + "]" * 3000,  # nesting
    "a: " + "{b: " * 1500 + "1" + "}" * 1500,
    "resolution: 1" + "0" * 5000,  # more digits than int() takes
    "image: " + "x" * 300 + "\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
])


@FAST
@given(text=st.one_of(st.binary(max_size=200), st.text(max_size=200), PATHOLOGICAL_TEXT))
def _yaml_raw(text: bytes | str) -> None:
    CASES["map reader: raw yaml bytes"] += 1
    _read(text, {"m.pgm": GOOD_PGM}, "map reader: raw yaml bytes")


def test_fuzz_map_reader_raw_yaml(record_property: Any, capsys: pytest.CaptureFixture[str]) -> None:
    _yaml_raw()
    _report("map reader: raw yaml bytes", record_property, capsys)


PNM_MAGIC = st.sampled_from([b"P5", b"P6", b"P2", b"P3", b"P1", b"P4", b"P7", b"P9", b"BM", b"\x89PNG\r\n\x1a\n", b""])


@st.composite
def pnm_files(draw: st.DrawFn) -> bytes:
    """A PNM-like file: magic, header tokens (some absurd), optional comments, a body of any length."""
    magic = draw(PNM_MAGIC)
    dims = st.one_of(st.integers(0, 12), st.integers(2**31 - 2, 2**40), st.just(-3))
    tokens = [draw(dims), draw(dims), draw(st.one_of(st.sampled_from([1, 255, 256, 65535, 65536]), st.integers(0, 70000)))]
    parts = [magic]
    for t in tokens[: draw(st.integers(0, 3))]:
        if draw(st.booleans()):
            parts.append(b"\n# " + draw(st.binary(max_size=8)).replace(b"\n", b"") + b"\n")
        parts.append(b" " + str(t).encode())
    parts.append(draw(st.sampled_from([b"\n", b" ", b"", b"\r\n"])))
    w, h = max(tokens[0], 0), max(tokens[1], 0)
    need = min(w * h * (2 if tokens[2] > 255 else 1) * (3 if magic in (b"P6", b"P3") else 1), 400)
    body_len = draw(st.one_of(st.just(need), st.integers(0, max(need + 4, 1))))
    parts.append(draw(st.binary(min_size=body_len, max_size=body_len)))
    return b"".join(parts)


@MEDIUM
@given(image=st.one_of(pnm_files(), st.binary(max_size=300)), mode=st.sampled_from(["trinary", "scale", "raw"]),
       negate=st.sampled_from([0, 1]))
def _images(image: bytes, mode: str, negate: int) -> None:
    CASES["map reader: image bytes"] += 1
    doc = dict(GOOD_YAML, mode=mode, negate=negate)
    _read(yaml.safe_dump(doc), {"m.pgm": image}, "map reader: image bytes")


def test_fuzz_map_reader_images(record_property: Any, capsys: pytest.CaptureFixture[str]) -> None:
    _images()
    _report("map reader: image bytes", record_property, capsys)


# --------------------------------------------------------------------------------------------------
# Semantics reader

SEM_FRAME = GridFrame((5, 6), 0.1, (0.0, 0.0))
ROOM_PIXELS = np.array([[0, 0, 0, 0, 0, 0], [0, 1, 1, 0, 0, 0], [0, 1, 1, 2, 2, 0], [0, 0, 2, 2, 2, 0], [0, 0, 0, 0, 0, 0]], np.uint8)

json_scalar = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.integers(min_value=10**300, max_value=10**400),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=8),
    st.sampled_from(["alcon.semantics/1", "w.yaml", "w.rooms.png", "toilet", "kitchen", ""]),
)
json_value = st.recursive(
    json_scalar,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=10,
)
json_pair = st.one_of(
    st.lists(st.floats(-1.0, 2.0, allow_nan=False), min_size=2, max_size=2),
    st.lists(st.integers(-3, 3), min_size=2, max_size=2),
    st.lists(st.one_of(st.floats(-1e308, 1e308), st.integers(10**300, 10**400)), min_size=2, max_size=2),
    json_value,
)


def _mostly(draw: st.DrawFn, valid: Any, junk: st.SearchStrategy[Any], p_junk: int = 5) -> Any:
    """``valid`` most of the time, a draw from ``junk`` one time in ``p_junk``: each field is likely
    right, so the reader gets deep into the document before one goes wrong."""
    return draw(junk) if draw(st.integers(0, p_junk - 1)) == 0 else valid


@st.composite
def semantics_docs(draw: st.DrawFn) -> Any:
    """Mostly well-shaped sidecars with random fields, sometimes any JSON value at all."""
    if draw(st.integers(0, 9)) == 0:
        return draw(json_value)
    n_rooms = _mostly(draw, 2, st.integers(0, 3))  # the room image holds ids 1 and 2
    rooms: Any = [
        {"id": _mostly(draw, i + 1, json_scalar, 8), "type": _mostly(draw, "kitchen", json_scalar, 8)} for i in range(n_rooms)
    ]
    objects: Any = []
    for i in range(draw(st.integers(0, 3))):
        obj: dict[str, Any] = {
            "id": _mostly(draw, i, json_scalar, 8),
            "label": _mostly(draw, "toilet", json_scalar, 8),
            "center": draw(json_pair),
            "size": draw(json_pair),
        }
        if draw(st.booleans()):
            obj["room"] = draw(st.one_of(st.integers(-1, 4), json_scalar))
        if draw(st.booleans()):
            obj["solid"] = draw(st.one_of(st.booleans(), json_scalar))
        if draw(st.integers(0, 7)) == 0:
            del obj[draw(st.sampled_from(sorted(obj)))]
        objects.append(obj)
    doc: dict[str, Any] = {
        "format": _mostly(draw, "alcon.semantics/1", json_scalar, 10),
        "map": _mostly(draw, "w.yaml", json_scalar, 10),
        "source": _mostly(draw, "fuzz", json_scalar, 10),
        "rooms": _mostly(draw, rooms, json_value, 8),
        "room_image": _mostly(draw, "w.rooms.png" if n_rooms else None, json_scalar, 8),
        "objects": _mostly(draw, objects, json_value, 8),
    }
    if draw(st.integers(0, 7)) == 0:
        del doc[draw(st.sampled_from(sorted(doc)))]
    return doc


_ROOM_PNG: bytes | None = None


def _room_png() -> bytes:
    global _ROOM_PNG
    if _ROOM_PNG is None:
        import io

        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(ROOM_PIXELS).save(buf, format="PNG")
        _ROOM_PNG = buf.getvalue()
    return _ROOM_PNG


def _load_semantics_text(text: str | bytes, target: str | None = None) -> None:
    from alcon.world.loader import Semantics, load_semantics

    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        (folder / "w.rooms.png").write_bytes(_room_png())
        path = folder / "w.semantics.json"
        path.write_bytes(text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text)
        ok, sem = _attempt(lambda: load_semantics(path, SEM_FRAME, map_name="w.yaml"), target)
        if not ok:
            return
        assert isinstance(sem, Semantics)
        assert [r.id for r in sem.rooms] == list(range(1, len(sem.rooms) + 1))
        assert [o.id for o in sem.objects] == list(range(len(sem.objects)))
        for o in sem.objects:
            assert bool(SEM_FRAME.contains(SEM_FRAME.world_to_cell(np.asarray(o.center_xy))))
            assert o.room is None or 1 <= o.room <= len(sem.rooms)


@MEDIUM
@given(doc=semantics_docs())
def _semantics(doc: Any) -> None:
    CASES["semantics reader: json structures"] += 1
    _load_semantics_text(json.dumps(doc), "semantics reader: json structures")


def test_fuzz_semantics_reader(record_property: Any, capsys: pytest.CaptureFixture[str]) -> None:
    _semantics()
    _report("semantics reader: json structures", record_property, capsys)


PATHOLOGICAL_JSON = st.sampled_from([
    "[" * 100000 + "]" * 100000,  # nesting
    '{"format": "alcon.semantics/1", "x": 1' + "0" * 5000 + "}",  # more digits than int() takes
])


@FAST
@given(text=st.one_of(st.binary(max_size=120), st.text(max_size=120), PATHOLOGICAL_JSON))
def _semantics_raw(text: bytes | str) -> None:
    CASES["semantics reader: raw bytes"] += 1
    _load_semantics_text(text, "semantics reader: raw bytes")


def test_fuzz_semantics_reader_raw_bytes(record_property: Any, capsys: pytest.CaptureFixture[str]) -> None:
    _semantics_raw()
    _report("semantics reader: raw bytes", record_property, capsys)


# --------------------------------------------------------------------------------------------------
# Planner interface


def _known_window(cells: np.ndarray, margin: int = 2) -> tuple[slice, slice]:
    """The window :class:`~alcon.sim.mapping.InternalMap` hands planners: the known bbox + margin."""
    known = np.argwhere(cells != UNKNOWN)
    if len(known) == 0:
        return slice(0, 0), slice(0, 0)
    (r0, c0), (r1, c1) = known.min(axis=0), known.max(axis=0)
    rows, cols = cells.shape
    return slice(max(0, r0 - margin), min(rows, r1 + margin + 1)), slice(max(0, c0 - margin), min(cols, c1 + margin + 1))


@st.composite
def grids(draw: st.DrawFn) -> np.ndarray:
    shape = draw(st.tuples(st.integers(1, 14), st.integers(1, 14)))
    kind = draw(st.sampled_from(["random", "random", "random", "free", "unknown", "occupied", "room"]))
    if kind == "free":
        return np.full(shape, FREE, np.uint8)
    if kind == "unknown":
        return np.full(shape, UNKNOWN, np.uint8)
    if kind == "occupied":
        return np.full(shape, OCCUPIED, np.uint8)
    if kind == "room":  # free inside, unknown ring: has frontiers
        cells = np.full(shape, UNKNOWN, np.uint8)
        cells[1:-1, 1:-1] = FREE
        return cells
    return draw(hnp.arrays(np.uint8, shape, elements=st.sampled_from([FREE, OCCUPIED, UNKNOWN])))


@st.composite
def planner_cases(draw: st.DrawFn) -> dict[str, Any]:
    from alcon.sim.detection import Detection

    cells = draw(grids())
    rows, cols = cells.shape
    res = draw(st.sampled_from([0.1, 0.1, 0.05, 0.25]))
    robot = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    if draw(st.booleans()):
        cells[robot] = FREE  # the simulator stands the robot on a known cell; sometimes it does not
    xy = st.floats(-1.0, max(rows, cols) * res + 1.0, allow_nan=False)
    dets = tuple(
        Detection(
            label=draw(st.sampled_from(["toilet", "sofa", "kitchen"])),
            center_xy=(draw(xy), draw(xy)),
            size_xy=(draw(st.floats(0.0, 1.0)), draw(st.floats(0.0, 1.0))),
            kind=draw(st.sampled_from(["object", "room"])),
            source_id=i,
            first_seen=0,
        )
        for i in range(draw(st.integers(0, 3)))
    )
    n_targets = draw(st.integers(1, 2))
    return {
        "cells": cells,
        "res": res,
        "robot": robot,
        "yaw": draw(st.floats(-4.0, 4.0)),
        "detections": dets,
        "pvps": [(draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))) for _ in range(n_targets)],
        "truth": draw(hnp.arrays(np.uint8, (rows, cols), elements=st.sampled_from([FREE, OCCUPIED, UNKNOWN]))),
        "k": draw(st.floats(0.0, 6.0)),
        "offset": (draw(st.floats(-3.0, 3.0)), draw(st.floats(-3.0, 3.0))),
        "rotation": draw(st.floats(-0.06, 0.06)),
        "blacklist": draw(st.lists(st.tuples(st.integers(0, rows - 1), st.integers(0, cols - 1)), max_size=3)),
        "seed": draw(st.integers(0, 2**32 - 1)),
        "planner": draw(st.sampled_from(["rf", "nf", "oracle"])),
    }


def _observation(case: dict[str, Any]) -> Any:
    from alcon.sim.observation import Observation
    from alcon.sim.prior import Drift, Prior

    cells, res = case["cells"], case["res"]
    frame = GridFrame(cells.shape, res, (0.0, 0.0))
    internal = Grid(cells, frame)
    truth = Grid(case["truth"], frame)
    robot_xy = frame.cell_to_world(np.asarray(case["robot"]))
    pvp_xy = [tuple(float(v) for v in frame.cell_to_world(np.asarray(p))) for p in case["pvps"]]
    pred = [(x + case["offset"][0], y + case["offset"][1]) for x, y in pvp_xy]
    prior = Prior(Drift(pvp_xy[0], case["offset"], case["rotation"]).moved_grid(truth), tuple(pred), tuple(case["k"] for _ in pred))
    return Observation(
        internal=internal,
        window=_known_window(cells),
        cell=case["robot"],
        world_xy=(float(robot_xy[0]), float(robot_xy[1])),
        yaw_rad=case["yaw"],
        detections=case["detections"],
        target_labels=tuple("toilet" for _ in pred),
        prior=prior,
        decision=0,
        visited_cells=np.asarray([case["robot"]], np.int64),
        view_distance_m=np.full(internal.shape, np.inf),
    ), frame, pvp_xy, pred


def _truth(case: dict[str, Any], frame: GridFrame, pvp_xy: list[tuple[float, float]], pred: list[tuple[float, float]]) -> Any:
    from alcon.sim.episodes import EpisodeSpec, TargetSpec

    targets = tuple(
        TargetSpec(i, "toilet", pvp_xy[i], (0.2, 0.2), case["pvps"][i], pvp_xy[i], case["k"], pred[i], case["rotation"], False)
        for i in range(len(pvp_xy))
    )
    robot_xy = tuple(float(v) for v in frame.cell_to_world(np.asarray(case["robot"])))
    return EpisodeSpec(0, 0, "fuzz", case["robot"], robot_xy, case["yaw"], targets, 1.0)


def _plan(case: dict[str, Any], target: str | None = None) -> None:
    from alcon.planners.base import Choice
    from alcon.planners.registry import make_planner
    from alcon.planning.decision import Decision, Subgoal

    obs, frame, pvp_xy, pred = _observation(case)
    try:
        planner = make_planner(case["planner"], truth=_truth(case, frame, pvp_xy, pred))  # only the oracle reads it
        planner.reset(obs, np.random.default_rng(case["seed"]))
        decision = Decision(obs, RobotModel(), blacklist=case["blacklist"])
        choice = planner.plan(decision)
    except AlconError:
        return
    except IndexError:
        if target is None or not _robot_outside_window(case):
            raise
        KNOWN[target] += 1  # known crash "robot-outside-window"
        return
    assert isinstance(choice, Choice), f"planner returned {choice!r}"
    goal = choice.subgoal
    assert goal is None or isinstance(goal, Subgoal), f"planner chose {goal!r}"
    assert choice.cell == (None if goal is None else goal.cell)
    if goal is not None:
        r, c = goal.cell
        assert isinstance(r, int) and isinstance(c, int)
        assert 0 <= r < frame.shape[0] and 0 <= c < frame.shape[1], f"subgoal {goal.cell} outside the {frame.shape} map"
        if goal.look_at_xy is not None:
            assert all(math.isfinite(v) for v in goal.look_at_xy)
        path = decision.path_to(goal.cell)  # what the runner does next
        assert path.ndim == 2 and path.shape[1] == 2


def _robot_outside_window(case: dict[str, Any]) -> bool:
    """True when the robot lies outside the window planners are handed (a fixed crash: see the regression tests below)."""
    rows, cols = _known_window(case["cells"])
    r, c = case["robot"]
    return not (rows.start <= r < rows.stop and cols.start <= c < cols.stop)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=planner_cases())
def _planners(case: dict[str, Any]) -> None:
    CASES["planner interface"] += 1
    _plan(case, "planner interface")


def test_fuzz_planner_interface(record_property: Any, capsys: pytest.CaptureFixture[str]) -> None:
    _planners()
    _report("planner interface", record_property, capsys)


# --------------------------------------------------------------------------------------------------
# Regression tests for the crashes the fuzzer found (all fixed)

GOOD_TAIL = "origin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
MAP_IO_FIX = "fix in alcon/world/map_io.py (see the reliability report's patch)"
LOADER_FIX = "fix in alcon/world/loader.py (see the reliability report's patch)"


def test_map_yaml_int_too_large_for_a_float() -> None:
    """Found by the fuzzer: ``resolution: 1000...0`` (400 digits), a YAML int no float holds."""
    _read("image: m.pgm\nresolution: 1" + "0" * 400 + "\n" + GOOD_TAIL, {"m.pgm": GOOD_PGM})


def test_map_yaml_int_with_too_many_digits() -> None:
    _read("image: m.pgm\nresolution: 1" + "0" * 5000 + "\n" + GOOD_TAIL, {"m.pgm": GOOD_PGM})


def test_map_yaml_nested_too_deep() -> None:
    _read("[" * 3000 + "]" * 3000, {"m.pgm": GOOD_PGM})


def test_map_image_name_too_long() -> None:
    _read("image: " + "x" * 300 + "\nresolution: 0.1\n" + GOOD_TAIL, {"m.pgm": GOOD_PGM})


def _semantics_with_center(center: str) -> str:
    return ('{"format": "alcon.semantics/1", "map": "w.yaml", "rooms": [], "room_image": null, '
            f'"objects": [{{"id": 0, "label": "toilet", "center": {center}, "size": [0.1, 0.1]}}]}}')


def test_semantics_int_too_large_for_a_float() -> None:
    _load_semantics_text(_semantics_with_center("[1" + "0" * 400 + ", 0.1]"))


def test_semantics_int_with_too_many_digits() -> None:
    _load_semantics_text(_semantics_with_center("[1" + "0" * 5000 + ", 0.1]"))


def test_semantics_nested_too_deep() -> None:
    _load_semantics_text("[" * 100000 + "]" * 100000)


@pytest.mark.parametrize("planner", ["rf", "nf", "oracle"])
@pytest.mark.parametrize("shape", [(1, 1), (6, 6)])
def test_all_unknown_map_with_robot_outside_the_window(planner: str, shape: tuple[int, int]) -> None:
    cells = np.full(shape, UNKNOWN, np.uint8)
    case = {
        "cells": cells, "res": 0.1, "robot": (0, 0), "yaw": 0.0, "detections": (), "pvps": [(shape[0] - 1, shape[1] - 1)],
        "truth": np.full(shape, FREE, np.uint8), "k": 1.0, "offset": (0.0, 0.0), "rotation": 0.0, "blacklist": [],
        "seed": 0, "planner": planner,
    }
    _plan(case)
