"""ALCON as the waypoint-planner module of an active-SLAM system (SPEC §14; paper "System overview", Fig. D).

:class:`WaypointPlanner` is what a robot stack calls: a passive-SLAM module supplies the drifted
prior map and the growing internal map, the robot its poses and detections, the task the PVP
candidates and K; the module returns subgoals (:class:`Waypoint`) to a path planner. It wraps any
registered planner (:func:`~alcon.planners.registry.make_planner`) and builds the
:class:`~alcon.sim.observation.Observation`, :class:`~alcon.sim.prior.Prior` and
:class:`~alcon.planning.decision.Decision` itself.

* **Maps** follow ``nav_msgs/OccupancyGrid``: a :class:`~alcon.world.map_io.RosMap`, any object with
  ``data`` (int8 −1/0..100, shape (height, width), row 0 = min y; or flat, with ``width`` and
  ``height``), ``resolution`` (m) and ``origin`` (x, y, yaw), or a ROS message with ``info``.
  Cells are classified as map_saver's trinary mode does (thresholds of the map, else 0.65/0.196).
  A rotated origin is refused.
* **Planning grid.** Every map is resampled conservatively to ``planning_resolution_m`` cells
  (:mod:`alcon.world.resample`). [ours] The planning frame is fixed at the first step: the
  lattice, through the internal map's origin, that covers the internal and the prior map. An
  internal map that later outgrows it grows the frame by whole cells plus ``frame_margin_m``; the
  module's own record moves with it, the wrapped planner starts afresh (a warning says so).
* **Only what a robot has.** Views are the poses given to :meth:`WaypointPlanner.observe` (at the
  view rate), those passed to :meth:`WaypointPlanner.step`, and each step's own pose; visited cells
  and view distances are derived from them with the camera model (``robot``) on the internal map
  (:mod:`alcon.sim.views`), the simulator's one derivation, when the planner reads them.
* **Incremental.** The resampled internal map, the prior on the planning grid, the view record and
  the planner are kept between steps; a step resamples only the block of the internal map that
  changed.
* **The protocol's bookkeeping** (SPEC §4.9, explore_lite): the first ``warmup_decisions`` steps use
  the random-frontier planner; a subgoal that cannot be reached, or that is reached twice while
  its frontier stays open, is blacklisted.
* **Bad input** raises one :class:`~alcon.errors.AlconError` and changes nothing.

:func:`play_episode` is the simulator as a client of the module: it plays one LD-ALC episode's
robot side, feeding the simulated internal map, poses and detections, and gives the same episode
as :func:`~alcon.planners.episode.run_protocol`.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError, finite
from alcon.planners.base import Choice, Planner, Reason
from alcon.planners.episode import SubgoalLedger
from alcon.planners.geometric import RandomFrontier
from alcon.planners.registry import PLANNERS, make_planner
from alcon.planning.decision import Decision
from alcon.sim.detection import Detection
from alcon.sim.episodes import EpisodeConfig
from alcon.sim.observation import Observation
from alcon.sim.prior import Drift, Prior
from alcon.sim.robot import RobotModel
from alcon.sim.simulation import Simulation
from alcon.sim.views import PendingViews, ViewRecord
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid, GridFrame
from alcon.world.map_io import DEFAULT_FREE_THRESH, DEFAULT_OCCUPIED_THRESH, grid_to_rosmap
from alcon.world.resample import PLANNING_RESOLUTION_M, covering_cells, extent_xy, lattice_frame, resample_masks, same_frame, sub_frame

Pose = tuple[float, float, float]
"""A robot pose: x (m), y (m), yaw (rad), in the internal map's frame."""


@dataclass(frozen=True)
class Candidate:
    """A PVP candidate: where the prior map says the viewpoint of a landmark is."""

    x: float
    """Predicted PVP x (m), in the prior map's frame."""
    y: float
    """Predicted PVP y (m), in the prior map's frame."""
    label: str
    """The landmark object's label, e.g. ``"refrigerator"`` (the ON goal)."""
    k_m: float | None = None
    """K (m): the true PVP lies within K of (x, y); None takes ``start``'s ``k_m``."""


@dataclass(frozen=True)
class ObjectDetection:
    """An object (or room cue) the robot's detector reports, in the internal map's frame."""

    label: str
    """Object label or room type."""
    center_xy: tuple[float, float]
    """Box centre (m)."""
    size_xy: tuple[float, float]
    """Box extent (m) along x and y."""
    score: float | None = None
    """The detector's confidence in [0, 1], if it has one; below ``min_score`` the detection is ignored."""
    kind: Literal["object", "room"] = "object"
    """An object, or a room cue (its centre the centroid of what has been seen of the room)."""
    id: int | None = None
    """A stable id of the instance across steps (a tracker's); None: an object is known by its
    label and the planning cell of its centre, a room cue by its type."""


@dataclass(frozen=True)
class Waypoint:
    """The module's answer: the next subgoal, in the internal map's frame."""

    x: float
    """Subgoal x (m): the centre of a cell of the internal map as given: of its cells inside the
    chosen planning cell, the free one nearest the planning cell's centre (ties: the first by
    row, then column), else the one holding that centre."""
    y: float
    """Subgoal y (m)."""
    yaw: float | None
    """Heading to take on arrival (rad): toward ``look_at_xy``, else toward the nearest unknown
    space; None when neither applies (keep the heading of arrival)."""
    reason: Reason
    """``frontier``, ``approach target``, ``belief``, ``recovery``, or ``done`` (nothing left: the
    waypoint is the robot's own pose)."""
    look_at_xy: tuple[float, float] | None = None
    """A point to face on arrival (a detected object, a view the belief wants), or None."""


@dataclass(frozen=True)
class WaypointConfig:
    """Options of :class:`WaypointPlanner` (SPEC §14)."""

    planning_resolution_m: float = PLANNING_RESOLUTION_M
    """Cell size of the planning grid every map is resampled to (paper: 0.1 m)."""
    robot: RobotModel = RobotModel()
    """The robot: its radius, camera model (FOV, recognition radius) and detection model."""
    seed: int | tuple[int, ...] | None = None
    """Seed of the planner's random stream (``numpy.random.default_rng``); None: fresh entropy."""
    warmup_decisions: int = 0
    """Steps decided by the random-frontier planner first: the LD-ALC protocol's phase 1 (S = 5,
    SPEC §4.9) when playing a benchmark episode; 0 for a robot."""
    k_max_m: float = EpisodeConfig().k_max_m
    """The top of the K range: K_max of the ``linear`` w_ALC rule (SPEC §11)."""
    frame_margin_m: float = 5.0
    """Margin added around the planning frame when the internal map outgrows it [ours]."""
    min_score: float = 0.0
    """Detections with a score below this are ignored."""


_OPTIONS = tuple(f.name for f in fields(WaypointConfig))


# ----------------------------------------------------------------------------------------- input


def _pair(value: Any, what: str) -> tuple[float, float]:
    try:
        a, b = value
    except (TypeError, ValueError):
        raise AlconError(f"{what} must be a pair of numbers (m), got {value!r}") from None
    return finite(a, what), finite(b, what)


def _pose(value: Any, what: str = "pose") -> Pose:
    try:
        x, y, yaw = value
    except (TypeError, ValueError):
        raise AlconError(f"{what} must be (x m, y m, yaw rad), got {value!r}") from None
    return finite(x, f"{what} x"), finite(y, f"{what} y"), finite(yaw, f"{what} yaw")


@dataclass(frozen=True, eq=False)
class _MapInput:
    """A validated occupancy map: raw int8 data (row 0 = min y) and its placement."""

    data: NDArray[np.int8]
    frame: GridFrame
    occupied_thresh: float
    free_thresh: float

    def masks(self, rows: tuple[int, int], cols: tuple[int, int]) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Occupied and free cells of a block (half-open rows and columns), as map_saver's trinary
        mode classifies them (:func:`~alcon.world.map_io.rosmap_to_grid`): values 0..100 at or above
        ``rint(100 occupied_thresh)`` are occupied, at or below ``rint(100 free_thresh)`` free (free
        wins where both hold); the rest is unknown."""
        v = self.data[rows[0] : rows[1], cols[0] : cols[1]]
        known = (v >= 0) & (v <= 100)
        free = known & (v <= int(np.rint(self.free_thresh * 100.0)))
        occupied = known & (v >= int(np.rint(self.occupied_thresh * 100.0))) & ~free
        return occupied, free

    def classify(self, rows: tuple[int, int], cols: tuple[int, int]) -> NDArray[np.uint8]:
        """Trinary cells of a block (:meth:`masks`)."""
        occupied, free = self.masks(rows, cols)
        out = np.full(occupied.shape, UNKNOWN, dtype=np.uint8)
        out[occupied] = OCCUPIED
        out[free] = FREE
        return out

    def contains(self, x: float, y: float) -> bool:
        (x0, y0), (x1, y1) = extent_xy(self.frame)
        return x0 <= x < x1 and y0 <= y < y1


def _yaw_of_quaternion(q: Any) -> float:
    return 2.0 * math.atan2(float(getattr(q, "z", 0.0)), float(getattr(q, "w", 1.0)))


def float32_decimal(value: float) -> float:
    """The value a ``float32`` message field carries, as the shortest decimal that gives that float32
    (0.1, not 0.10000000149), so a map's cells fall on the planning grid they were made on."""
    return float(str(np.float32(value)))


def _read_map(m: Any, what: str) -> _MapInput:
    """Validate a map given as a RosMap, an object with its fields, or a ``nav_msgs/OccupancyGrid``."""
    info = getattr(m, "info", None)
    try:
        if info is not None:
            resolution, width, height = float32_decimal(info.resolution), info.width, info.height
            origin: Any = (info.origin.position.x, info.origin.position.y, _yaw_of_quaternion(info.origin.orientation))
        else:
            resolution, origin = m.resolution, m.origin
            width, height = getattr(m, "width", None), getattr(m, "height", None)
        raw = m.data
    except AttributeError as err:
        raise AlconError(f"the {what} must have data, resolution and origin (nav_msgs/OccupancyGrid fields): {err}") from None
    res = finite(resolution, f"the {what}'s resolution")
    if res <= 0:
        raise AlconError(f"the {what}'s resolution must be > 0 m, got {res}")
    try:
        origin = tuple(origin)
    except TypeError:
        raise AlconError(f"the {what}'s origin must be (x, y, yaw), got {origin!r}") from None
    if len(origin) not in (2, 3):
        raise AlconError(f"the {what}'s origin must be (x, y, yaw), got {origin!r}")
    ox, oy = (finite(v, f"the {what}'s origin") for v in origin[:2])
    if len(origin) == 3 and finite(origin[2], f"the {what}'s origin yaw") != 0.0:
        raise AlconError(f"the {what}'s origin is rotated (yaw {float(origin[2])}); only yaw 0 is supported")
    data = np.asarray(raw)
    if data.dtype.kind not in "iub":
        raise AlconError(f"the {what}'s data must be integer occupancy (-1 unknown, 0..100), got {data.dtype}")
    if data.ndim == 1:
        if width is None or height is None:
            raise AlconError(f"the {what}'s data is flat: width and height are needed")
        w, h = int(width), int(height)
        if w < 0 or h < 0 or data.size != w * h:
            raise AlconError(f"the {what}'s data holds {data.size} cells, not width x height = {w} x {h} = {w * h}")
        data = data.reshape(h, w)
    elif data.ndim == 2:
        if width is not None and height is not None and (int(height), int(width)) != data.shape:
            raise AlconError(f"the {what}'s data is {data.shape[1]} x {data.shape[0]} cells, not width x height = {width} x {height}")
    else:
        raise AlconError(f"the {what}'s data must be 2-D (height, width) or flat, got shape {data.shape}")
    if data.size == 0:
        raise AlconError(f"the {what} is empty (0 cells)")
    if data.dtype != np.int8:
        if data.min() < -128 or data.max() > 127:
            raise AlconError(f"the {what}'s data must fit int8 (-1 unknown, 0..100)")
        data = data.astype(np.int8)
    occ = finite(getattr(m, "occupied_thresh", DEFAULT_OCCUPIED_THRESH), f"the {what}'s occupied_thresh")
    free = finite(getattr(m, "free_thresh", DEFAULT_FREE_THRESH), f"the {what}'s free_thresh")
    frame = GridFrame((int(data.shape[0]), int(data.shape[1])), res, (ox, oy))
    return _MapInput(data, frame, occ, free)


def _changed_rows(old: NDArray[np.int8], new: NDArray[np.int8]) -> tuple[int, int] | None:
    """A half-open range of rows holding every cell in which two maps of one shape differ (None:
    they are equal), found eight cells at a time: it may reach one row further than the last
    difference, to the end of its 8-cell word."""
    a, b = np.ascontiguousarray(old).reshape(-1), np.ascontiguousarray(new).reshape(-1)
    n = a.size - a.size % 8
    where = np.flatnonzero(a[:n].view(np.uint64) != b[:n].view(np.uint64)) * 8
    tail = np.flatnonzero(a[n:] != b[n:]) + n
    if not len(where) and not len(tail):
        return None
    width = old.shape[1]
    first = int(where[0]) if len(where) else int(tail[0])
    last = int(tail[-1]) if len(tail) else int(where[-1]) + 7
    return first // width, min(last // width, old.shape[0] - 1) + 1


def _detections(dets: Iterable[ObjectDetection]) -> list[ObjectDetection]:
    out = []
    for i, d in enumerate(dets):
        if not isinstance(d, ObjectDetection):
            raise AlconError(f"detection {i} must be an ObjectDetection, got {type(d).__name__}")
        if not isinstance(d.label, str) or not d.label.strip():
            raise AlconError(f"detection {i} has no label")
        _pair(d.center_xy, f"detection {i} ({d.label}) centre")
        sx, sy = _pair(d.size_xy, f"detection {i} ({d.label}) size")
        if sx < 0 or sy < 0:
            raise AlconError(f"detection {i} ({d.label}) size must not be negative, got {(sx, sy)}")
        if d.score is not None:
            finite(d.score, f"detection {i} ({d.label}) score")
        if d.kind not in ("object", "room"):
            raise AlconError(f"detection {i} ({d.label}) kind must be 'object' or 'room', got {d.kind!r}")
        out.append(d)
    return out


# ----------------------------------------------------------------------------------------- module


def _build(name: str, config: WaypointConfig) -> Planner:
    """A fresh planner of a registered name; one that needs the episode's truth is refused.

    A planner that reasons about what the robot could have seen (``alcon+``) is given the
    module's robot model.
    """
    if not isinstance(name, str) or name not in PLANNERS:
        return make_planner(str(name))  # raises the registry's "unknown planner" error
    episode = EpisodeConfig(k_min_m=min(EpisodeConfig().k_min_m, config.k_max_m), k_max_m=config.k_max_m)
    try:
        planner = make_planner(name, episode=episode)
    except AlconError as err:
        if "truth" in err.problem:
            raise AlconError(f"planner '{name}' needs the episode's ground truth, which a robot does not have; "
                             "choose a planner that plans on the robot's own knowledge") from None
        raise
    if isinstance(getattr(planner, "robot", None), RobotModel):
        planner.robot = config.robot  # type: ignore[attr-defined]
    return planner


class WaypointPlanner:
    """A planner as a robot stack calls it: ``start`` once per task, then ``observe`` and ``step``.

    ``WaypointPlanner(planner="alcon+", **options)``: any registered planner name but the oracles;
    the options are the fields of :class:`WaypointConfig`.
    """

    def __init__(self, planner: str = "alcon+", **options: Any):
        unknown = sorted(set(options) - set(_OPTIONS))
        if unknown:
            raise AlconError(f"unknown option '{unknown[0]}'; options are {', '.join(_OPTIONS)}")
        seed = options.get("seed")
        if isinstance(seed, Sequence) and not isinstance(seed, str):
            options["seed"] = tuple(int(s) for s in seed)
        config = WaypointConfig(**options)
        res = finite(config.planning_resolution_m, "planning_resolution_m")
        if res <= 0:
            raise AlconError(f"planning_resolution_m must be > 0 m, got {res}")
        if int(config.warmup_decisions) != config.warmup_decisions or config.warmup_decisions < 0:
            raise AlconError(f"warmup_decisions must be an int >= 0, got {config.warmup_decisions!r}")
        if finite(config.k_max_m, "k_max_m") < 0 or finite(config.frame_margin_m, "frame_margin_m") < 0:
            raise AlconError("k_max_m and frame_margin_m must be >= 0")
        finite(config.min_score, "min_score")
        self.name = planner
        """The wrapped planner's registered name."""
        self.config = config
        self._next: Planner | None = _build(planner, config)
        self._started = False

    # ------------------------------------------------------------------ task

    def start(self, prior_map: Any, candidates: Sequence[Candidate], k_m: float | None = None) -> None:
        """Begin a task: the prior map, the PVP candidates and K (for candidates without their own).

        Everything of an earlier task is forgotten; the planner is built afresh.
        """
        prior = _read_map(prior_map, "prior map")
        if isinstance(candidates, Candidate):
            candidates = [candidates]
        cands = list(candidates)
        if not cands:
            raise AlconError("at least one PVP candidate is needed")
        default_k = None if k_m is None else finite(k_m, "K")
        points, labels, ks = [], [], []
        for i, c in enumerate(cands):
            if not isinstance(c, Candidate):
                raise AlconError(f"candidate {i} must be a Candidate, got {type(c).__name__}")
            points.append(_pair((c.x, c.y), f"candidate {i} position"))
            if not isinstance(c.label, str) or not c.label.strip():
                raise AlconError(f"candidate {i} has no landmark label")
            k = default_k if c.k_m is None else finite(c.k_m, f"candidate {i} K")
            if k is None:
                raise AlconError(f"candidate {i} has no K: give Candidate.k_m or start(..., k_m=K)")
            if k < 0:
                raise AlconError(f"K must be >= 0 m, got {k} (candidate {i})")
            labels.append(c.label)
            ks.append(k)
        self._planner = self._next if self._next is not None else _build(self.name, self.config)
        self._next = None
        self._warmup = RandomFrontier()
        self._rng = np.random.default_rng(self.config.seed)
        self._prior_map = prior
        self._predictions = tuple(points)
        self._labels = tuple(labels)
        self._k = tuple(ks)
        self._frame: GridFrame | None = None
        self._plan: Grid | None = None
        self._prior: Prior | None = None
        self._views: ViewRecord | None = None
        self._raw: NDArray[np.int8] | None = None
        self._raw_frame: GridFrame | None = None
        self._known_box: tuple[int, int, int, int] | None = None
        self._poses: list[Pose] = []
        self._last_stamp = -math.inf
        self._last_map: _MapInput | None = None
        self._steps = 0
        self._ledger = SubgoalLedger()
        self._sent: tuple[int, int] | None = None
        self._ids: dict[tuple[Any, ...], int] = {}
        self._first_seen: dict[tuple[Any, ...], int] = {}
        self._reset_planner = True
        self.decision: Decision | None = None
        """The geometry of the last step."""
        self.choice: Choice | None = None
        """The wrapped planner's answer at the last step (its points and belief, for pictures)."""
        self._path: NDArray[np.int64] = np.zeros((0, 2), np.int64)
        self._started = True

    @property
    def planner(self) -> Planner:
        """The wrapped planner of the current task."""
        self._need_start()
        return self._planner

    def _need_start(self) -> None:
        if not self._started:
            raise AlconError("call start(prior_map, candidates, k_m) before observe or step")

    # ------------------------------------------------------------------ poses

    def observe(self, pose: Pose, stamp: float | None = None) -> None:
        """A view the robot took at ``pose`` (x m, y m, yaw rad; call at the view rate). ``stamp``
        (s), if given, must not go back in time. The view joins the record at the next step and is
        derived, on the map of that moment, when the planner reads the record (:mod:`alcon.sim.views`)."""
        self._need_start()
        p = _pose(pose)
        t = self._last_stamp if stamp is None else finite(stamp, "stamp")
        if t < self._last_stamp:
            raise AlconError(f"pose stamp {t} is older than the last one ({self._last_stamp})")
        if self._last_map is not None and not self._last_map.contains(p[0], p[1]):
            raise AlconError(f"pose ({p[0]:g}, {p[1]:g}) lies outside the internal map")
        self._poses.append(p)
        self._last_stamp = t

    # ------------------------------------------------------------------ decisions

    def step(self, internal_map: Any, pose: Pose, detections: Iterable[ObjectDetection] = (),
             poses: Iterable[Pose] = ()) -> Waypoint:
        """The next waypoint, given the internal map, the robot's pose, the detections so far and,
        optionally, the view poses since the last step (instead of :meth:`observe`)."""
        self._need_start()
        m = _read_map(internal_map, "internal map")
        p = _pose(pose)
        if not m.contains(p[0], p[1]):
            (x0, y0), (x1, y1) = extent_xy(m.frame)
            raise AlconError(f"pose ({p[0]:g}, {p[1]:g}) lies outside the internal map ({x0:g}..{x1:g}, {y0:g}..{y1:g} m)")
        history = [_pose(q, f"pose history entry {i}") for i, q in enumerate(poses)]
        for i, q in enumerate(history):
            if not m.contains(q[0], q[1]):
                raise AlconError(f"pose history entry {i} ({q[0]:g}, {q[1]:g}) lies outside the internal map")
        dets = _detections(detections)
        # Validated: from here on the state changes.
        self._update_frame(m)
        self._update_cells(m)
        assert self._plan is not None and self._views is not None and self._prior is not None
        frame = self._plan.frame
        views = np.array([*self._poses, *history, p], dtype=np.float64)
        self._poses = []
        cells = frame.world_to_cell(views[:, :2])
        inside = frame.contains(cells)
        if not inside.all():
            warnings.warn(f"{int((~inside).sum())} view pose(s) lie outside the planning frame; ignored", stacklevel=2)
        for (r, c), heading in zip(cells[inside].tolist(), views[inside, 2].tolist(), strict=True):
            self._views.add((r, c), heading)
        self._last_map = m
        cell = frame.world_to_cell((p[0], p[1]))
        robot = (int(cell[0]), int(cell[1]))
        obs = Observation(
            internal=self._plan,
            window=self._known_window(),
            cell=robot,
            world_xy=(p[0], p[1]),
            yaw_rad=p[2],
            detections=tuple(self._to_detections(dets)),
            target_labels=self._labels,
            prior=self._prior,
            decision=self._steps,
            visited_cells=self._views.visited_cells,
            view_distance_m=PendingViews(self._views, self._plan.cells),
        )
        if self._reset_planner:
            self._planner.reset(obs, self._rng)
            self._warmup.reset(obs, self._rng)
            self._reset_planner = False
        if self._sent is not None:
            self._ledger.arrived(self._sent, robot)
        decision = Decision(obs, blacklist=self._ledger.blacklist)
        choice = (self._warmup if self._steps < self.config.warmup_decisions else self._planner).plan(decision)
        self._steps += 1
        self.decision, self.choice = decision, choice
        goal = choice.subgoal
        self._path = decision.path_to(goal.cell) if goal is not None else np.zeros((0, 2), np.int64)
        self._sent = None
        if goal is not None and len(self._path) <= 1:
            self._ledger.give_up(goal.cell)  # nothing to drive: not proposed again
        elif goal is not None:
            self._sent = goal.cell
        if goal is None:
            return Waypoint(p[0], p[1], None, "done")
        x, y = self._caller_cell_centre(m, goal.cell)
        look = goal.look_at_xy
        if look is not None:
            yaw: float | None = math.atan2(look[1] - y, look[0] - x)
        else:
            yaw = decision.unknown_side_yaw(goal.cell)
        return Waypoint(x, y, yaw, choice.reason, look)

    def face(self, internal_map: Any) -> float | None:
        """On arrival: the heading (rad) from the last waypoint toward the unknown space near it, on
        the internal map as it is now (within the last step's known area), or None when none is
        left near it. The map updates the module's planning grid as :meth:`step` would."""
        self._need_start()
        m = _read_map(internal_map, "internal map")
        if self.decision is None or self._plan is None or self.choice is None or self.choice.subgoal is None:
            return None
        self._update_cells(m)
        return self.decision.unknown_side_yaw(self.choice.subgoal.cell)

    def path_xy(self) -> NDArray[np.float64]:
        """``(n, 2)`` points (m) of the shortest path on the planning grid from the robot to the
        last waypoint: planning cell centres, the robot's first; empty when it cannot be reached."""
        self._need_start()
        if self._plan is None or not len(self._path):
            return np.zeros((0, 2))
        return self._plan.cell_to_world(self._path)

    # ------------------------------------------------------------------ internals

    def _update_frame(self, m: _MapInput) -> None:
        """Fix the planning frame at the first step; grow it when the internal map outgrows it."""
        res = self.config.planning_resolution_m
        lo, hi = extent_xy(m.frame)
        if self._frame is None:
            plo, phi = extent_xy(self._prior_map.frame)
            frame = lattice_frame((min(lo[0], plo[0]), min(lo[1], plo[1])), (max(hi[0], phi[0]), max(hi[1], phi[1])),
                                  res, m.frame.origin_xy)
            self._set_frame(frame, (0, 0))
            return
        (flo, fhi) = extent_xy(self._frame)
        tol = 1e-6 * res
        if lo[0] >= flo[0] - tol and lo[1] >= flo[1] - tol and hi[0] <= fhi[0] + tol and hi[1] <= fhi[1] + tol:
            return
        g = self.config.frame_margin_m
        frame = lattice_frame((min(lo[0], flo[0]) - g, min(lo[1], flo[1]) - g), (max(hi[0], fhi[0]) + g, max(hi[1], fhi[1]) + g),
                              res, self._frame.origin_xy)
        shift = (int(round((self._frame.origin_xy[1] - frame.origin_xy[1]) / res)),
                 int(round((self._frame.origin_xy[0] - frame.origin_xy[0]) / res)))
        warnings.warn("the internal map outgrew the planning frame: the frame grew and the planner starts afresh", stacklevel=3)
        self._set_frame(frame, shift)

    def _set_frame(self, frame: GridFrame, shift: tuple[int, int]) -> None:
        dr, dc = shift
        cells = np.full(frame.shape, UNKNOWN, dtype=np.uint8)
        if self._plan is not None:
            old = self._plan.cells
            cells[dr : dr + old.shape[0], dc : dc + old.shape[1]] = old
        self._plan = Grid(cells, frame)
        pm = self._prior_map
        prior_cells = resample_masks(*pm.masks((0, pm.frame.shape[0]), (0, pm.frame.shape[1])), pm.frame, frame)
        self._prior = Prior(Grid(prior_cells, frame), Drift((0.0, 0.0), (0.0, 0.0), 0.0), self._predictions, self._k)
        if self._views is None:
            self._views = ViewRecord(frame.shape, frame.resolution_m, self.config.robot)
        else:
            self._views = self._views.moved(shift, frame.shape)
            self._ledger = self._ledger.shifted(dr, dc)
            self._sent = None if self._sent is None else (self._sent[0] + dr, self._sent[1] + dc)
            self._planner = _build(self.name, self.config)
            self._warmup = RandomFrontier()
            self._reset_planner = True
        self._frame = frame
        self._raw = None

    def _update_cells(self, m: _MapInput) -> None:
        """Resample the internal map onto the planning grid: all of it when its frame changed, else
        the block that changed since the last step."""
        assert self._plan is not None
        plan = self._plan.frame
        if self._raw is not None and self._raw_frame is not None and same_frame(self._raw_frame, m.frame):
            changed_rows = _changed_rows(self._raw, m.data)
            if changed_rows is None:
                return
            band = slice(changed_rows[0], changed_rows[1])
            changed = self._raw[band] != m.data[band]
            rows_any: NDArray[np.bool_] = np.any(changed, axis=1)
            cols_any: NDArray[np.bool_] = np.any(changed, axis=0)
            rows = (band.start + int(np.argmax(rows_any)), band.start + len(rows_any) - int(np.argmax(rows_any[::-1])))
            cols = (int(np.argmax(cols_any)), len(cols_any) - int(np.argmax(cols_any[::-1])))
            self._raw[rows[0] : rows[1], cols[0] : cols[1]] = m.data[rows[0] : rows[1], cols[0] : cols[1]]
        else:
            self._plan.cells[:] = UNKNOWN
            self._known_box = None
            self._raw = m.data.copy()
            self._raw_frame = m.frame
            rows, cols = (0, m.frame.shape[0]), (0, m.frame.shape[1])
        dst_rows, dst_cols = covering_cells(m.frame, plan, rows, cols)
        if dst_rows[1] <= dst_rows[0] or dst_cols[1] <= dst_cols[0]:
            return
        src_rows, src_cols = covering_cells(plan, m.frame, dst_rows, dst_cols)
        src, dst = sub_frame(m.frame, src_rows, src_cols), sub_frame(plan, dst_rows, dst_cols)
        block = m.classify(src_rows, src_cols) if same_frame(src, dst) else resample_masks(*m.masks(src_rows, src_cols), src, dst)
        self._plan.cells[dst_rows[0] : dst_rows[1], dst_cols[0] : dst_cols[1]] = block
        known = block != UNKNOWN
        rows_known: NDArray[np.bool_] = np.any(known, axis=1)
        if rows_known.any():
            cols_known: NDArray[np.bool_] = np.any(known, axis=0)
            r0 = dst_rows[0] + int(np.argmax(rows_known))
            r1 = dst_rows[0] + len(rows_known) - 1 - int(np.argmax(rows_known[::-1]))
            c0 = dst_cols[0] + int(np.argmax(cols_known))
            c1 = dst_cols[0] + len(cols_known) - 1 - int(np.argmax(cols_known[::-1]))
            box = self._known_box
            self._known_box = (r0, r1, c0, c1) if box is None else (min(box[0], r0), max(box[1], r1), min(box[2], c0), max(box[3], c1))

    def _known_window(self, margin: int = 2) -> tuple[slice, slice]:
        """The bounding box of every cell known so far plus ``margin`` cells, as the simulator's
        internal map keeps it (it never shrinks)."""
        assert self._plan is not None
        if self._known_box is None:
            return slice(0, 0), slice(0, 0)
        r0, r1, c0, c1 = (int(v) for v in self._known_box)
        rows, cols = self._plan.shape
        return slice(max(0, r0 - margin), min(rows, r1 + margin + 1)), slice(max(0, c0 - margin), min(cols, c1 + margin + 1))

    def _to_detections(self, dets: list[ObjectDetection]) -> list[Detection]:
        """The detections as the planners read them, each instance with a stable id."""
        assert self._plan is not None
        out = []
        for d in dets:
            if d.score is not None and d.score < self.config.min_score:
                continue
            if d.id is not None:
                key: tuple[Any, ...] = (d.kind, "id", int(d.id))
            elif d.kind == "room":
                key = (d.kind, d.label)
            else:
                c = self._plan.world_to_cell(d.center_xy)
                key = (d.kind, d.label, int(c[0]), int(c[1]))
            if key not in self._ids:
                self._ids[key] = int(d.id) if d.id is not None else -1 - len(self._ids)
                self._first_seen[key] = self._steps
            cx, cy = d.center_xy
            sx, sy = d.size_xy
            out.append(Detection(d.label, (float(cx), float(cy)), (float(sx), float(sy)), d.kind, self._ids[key], self._first_seen[key]))
        return out

    def _caller_cell_centre(self, m: _MapInput, cell: tuple[int, int]) -> tuple[float, float]:
        """The centre of the internal map's cell for a planning cell: a free one nearest the planning
        cell's centre where it overlaps any, else the one holding that centre."""
        assert self._plan is not None
        centre = self._plan.cell_to_world(cell)
        if same_frame(self._plan.frame, m.frame):
            return float(centre[0]), float(centre[1])
        rows, cols = covering_cells(self._plan.frame, m.frame, (cell[0], cell[0] + 1), (cell[1], cell[1] + 1))
        if rows[1] > rows[0] and cols[1] > cols[0]:
            block = m.classify(rows, cols)
            free = np.argwhere(block == FREE) + (rows[0], cols[0])
            if len(free):
                xy = m.frame.cell_to_world(free)
                # Nearest, in map cells; ties (a centre on a cell corner) go to the first in row order.
                d2 = np.round((((xy - centre) / m.frame.resolution_m) ** 2).sum(axis=1), 6)
                k = int(np.argmin(d2))
                return float(xy[k, 0]), float(xy[k, 1])
        own = m.frame.world_to_cell(centre)
        x, y = m.frame.cell_to_world(own)
        return float(x), float(y)


# ----------------------------------------------------------------------------------------- client


def play_episode(sim: Simulation, planner: WaypointPlanner) -> list[float]:
    """Play one LD-ALC episode with the simulator as the module's client; returns each step's time (ms).

    The robot side of :class:`~alcon.planners.episode.EpisodeStepper`: the start scan; then at each
    decision the internal map (as a ``RosMap``), the view poses since the last step, the robot's
    pose and every detection so far go to :meth:`WaypointPlanner.step`, and the robot drives the
    waypoint's :meth:`~WaypointPlanner.path_xy` (bumps, views every 0.25 m), faces the waypoint's
    point, or the unknown side the module finds on arrival (:meth:`~WaypointPlanner.face`), and
    looks around where a frontier stays open after an earlier visit.
    A waypoint with nothing to drive makes it look around; twice in a row ends the episode. With
    ``warmup_decisions`` and ``seed`` set as :func:`~alcon.eval.runner.run_episode` sets the
    protocol's phase 1 and planner stream, the episode is the direct path's.
    """
    prior = sim.prior
    candidates = [Candidate(float(x), float(y), t.label, float(k))
                  for (x, y), k, t in zip(prior.predictions_xy, prior.k_m, sim.spec.targets, strict=True)]
    planner.start(grid_to_rosmap(prior.grid), candidates)
    sim.scan()
    fed, idle = 0, 0
    arrivals = SubgoalLedger()  # the robot side's own count, for the look-around on a second visit
    times_ms: list[float] = []
    frame = sim.scene.grid.frame
    while not sim.done:
        poses = sim.view_poses[fed:]
        fed = len(sim.view_poses)
        internal = grid_to_rosmap(sim.internal.grid)
        detections = [ObjectDetection(d.label, d.center_xy, d.size_xy, kind=d.kind, id=d.source_id)  # type: ignore[arg-type]
                      for d in sim.detector.all]
        xy = sim.world_xy
        t0 = time.perf_counter()
        waypoint = planner.step(internal, (float(xy[0]), float(xy[1]), sim.yaw_rad), detections, poses)
        times_ms.append((time.perf_counter() - t0) * 1e3)
        sim.decisions += 1
        path = frame.world_to_cell(planner.path_xy()).reshape(-1, 2)
        if len(path) <= 1:
            idle += 1
            if idle >= 2:
                break
            sim.scan()
            continue
        idle = 0
        sim.follow(path)
        if sim.done:
            break
        gr, gc = (int(v) for v in frame.world_to_cell((waypoint.x, waypoint.y)))
        arrivals.arrived((gr, gc), sim.cell)
        if waypoint.look_at_xy is not None:
            here = sim.world_xy
            sim.turn_to(math.atan2(waypoint.look_at_xy[1] - here[1], waypoint.look_at_xy[0] - here[0]))
            continue
        yaw = planner.face(grid_to_rosmap(sim.internal.grid))
        if yaw is not None:
            sim.turn_to(yaw)
        if arrivals.reached.get((gr, gc), 0) >= 1 and planner.face(grid_to_rosmap(sim.internal.grid)) is not None:
            sim.scan()  # the frontier's far side was not covered by one view
    return times_ms
