"""ALCON as the waypoint-planner module of an active-SLAM system (SPEC §14; paper "System overview", Fig. D).

:class:`WaypointPlanner` is what a robot stack calls: a passive-SLAM module supplies the drifted
prior map and the growing internal map, the robot its poses and detections, the task the PVP
candidates and K; the module returns subgoals (:class:`Waypoint`) to a path planner. It wraps any
registered planner (:func:`~alcon.planners.registry.make_planner`) that plans on the robot's own
knowledge, builds the :class:`~alcon.sim.observation.Observation`, :class:`~alcon.sim.prior.Prior`
and :class:`~alcon.planning.decision.Decision` itself, and only plans. Its rooms:

* **One frame.** Poses, candidates, detections and waypoints are all in the frame of the maps
  given, in metres and radians; the prior map and the internal map must share that one frame (a
  passive-SLAM module publishes both in its map frame; alcon's mapped prior is made so, SPEC §4.1).
* **Maps** are read by :func:`~alcon.world.occupancy.read_occupancy` (``nav_msgs/OccupancyGrid``
  in any of its shapes, map_saver's trinary rule; a rotated origin is refused), and kept on the
  planning grid by :class:`~alcon.world.planning_map.PlanningMap`: resampled conservatively to
  ``planning_resolution_m`` cells, a block at a time, on a frame fixed at the first step and grown
  by ``frame_margin_m`` when the internal map outgrows it [ours] (the module's own record moves
  with it, the wrapped planner starts afresh; a warning says so).
* **Views** come only from what a robot has (:class:`~alcon.planners.pose_views.PoseViews`): the
  poses given to :meth:`WaypointPlanner.observe`, those passed to :meth:`WaypointPlanner.step`, and
  each step's own pose, derived with the camera model (``robot``) on the internal map.
* **The robot model** (``robot``) is the one the geometry plans for: its radius keeps every
  waypoint and path clear of known obstacles (:class:`~alcon.planning.decision.Decision`), and the
  wrapped planner is built for it.
* **The protocol's bookkeeping** (SPEC §4.9, explore_lite): the first ``warmup_decisions`` steps use
  the random-frontier planner; a subgoal that cannot be reached, or that is reached twice while
  its frontier stays open, is blacklisted.
* **Bad input** raises one :class:`~alcon.errors.AlconError` and changes nothing.
* **What it thinks**, for display (RViz, SPEC §14), as plain data in the maps' frame after each
  step: the frontier clusters it could choose (:meth:`WaypointPlanner.frontiers_xy`), the wrapped
  planner's score map and belief (:meth:`~WaypointPlanner.score_map_xy`,
  :meth:`~WaypointPlanner.belief_xy`) and the path (:meth:`~WaypointPlanner.path_xy`). Reading
  them moves no random stream and changes no later step.

:func:`play_episode` is the simulator as a client of the module: it plays one LD-ALC episode's
robot side with the stepper's own robot-side loop (:class:`~alcon.planners.episode.RobotSide`) and
gives the same episode as :func:`~alcon.planners.episode.run_protocol`.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError, finite
from alcon.planners.base import Choice, Planner, Reason
from alcon.planners.episode import RobotSide, SubgoalLedger
from alcon.planners.geometric import RandomFrontier
from alcon.planners.pose_views import Pose, PoseViews, read_history, read_pose
from alcon.planners.registry import make_planner, needs_truth
from alcon.planning.decision import Decision
from alcon.sim.detection import Detection
from alcon.sim.episodes import EpisodeConfig
from alcon.sim.observation import Observation
from alcon.sim.odometry import wrap_rad
from alcon.sim.prior import KErrorModel, Prior, k_error_model, prior_anchored
from alcon.sim.robot import RobotModel
from alcon.sim.simulation import Simulation
from alcon.world.grid import Grid, GridFrame, heading_rad
from alcon.world.map_io import grid_to_rosmap
from alcon.world.occupancy import OccupancyMap, read_occupancy
from alcon.world.planning_map import PlanningMap
from alcon.world.resample import PLANNING_RESOLUTION_M, extent_xy


@dataclass(frozen=True)
class Candidate:
    """A PVP candidate: where the prior map says the viewpoint of a landmark is."""

    x: float
    """Predicted PVP x (m), in the maps' frame."""
    y: float
    """Predicted PVP y (m), in the maps' frame."""
    label: str
    """The landmark object's label, e.g. ``"refrigerator"`` (the ON goal)."""
    k_m: float | None = None
    """K (m): the true PVP lies within K of (x, y); None takes ``start``'s ``k_m``."""


@dataclass(frozen=True)
class ObjectDetection:
    """An object (or room cue) the robot's detector reports, in the maps' frame."""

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
    """The module's answer: the next subgoal, in the maps' frame."""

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


@dataclass(frozen=True, eq=False)
class FrontierXY:
    """A frontier cluster of the last step, in the maps' frame (for display)."""

    points_xy: NDArray[np.float64]
    """``(n, 2)`` centres (m) of its frontier cells on the planning grid."""
    goal_xy: tuple[float, float]
    """Its subgoal (m): the centre of its reachable cell nearest its centroid."""
    size_m: float
    """Its length: the cell count times the planning resolution."""


@dataclass(frozen=True, eq=False)
class WorldGrid:
    """Values on a grid placed in the maps' frame (for display)."""

    values: NDArray[np.float64]
    """``(rows, cols)`` values; row 0 is the minimum y."""
    frame: GridFrame
    """Where the grid lies: its shape, cell size and the corner of cell (0, 0) (m)."""


@dataclass(frozen=True)
class WaypointConfig:
    """Options of :class:`WaypointPlanner` (SPEC §14)."""

    planning_resolution_m: float = PLANNING_RESOLUTION_M
    """Cell size of the planning grid every map is resampled to (paper: 0.1 m)."""
    robot: RobotModel = RobotModel()
    """The robot: its radius (the clearance of every path and waypoint), camera model (FOV,
    recognition radius) and detection model; SPEC §2–§3 defaults (0.18 m, 3.2 m / 40°)."""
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
    """A fresh planner of a registered name, built for the module's robot; a planner that declares
    it needs the episode's truth is refused (unknown names too, by the registry)."""
    if needs_truth(name):
        raise AlconError(f"planner '{name}' needs the episode's ground truth, which a robot does not have; "
                         "choose a planner that plans on the robot's own knowledge")
    episode = EpisodeConfig(k_min_m=min(EpisodeConfig().k_min_m, config.k_max_m), k_max_m=config.k_max_m)
    return make_planner(name, episode=episode, robot=config.robot)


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
        if not isinstance(config.robot, RobotModel):
            raise AlconError(f"robot must be an alcon.sim.robot.RobotModel, got {type(config.robot).__name__}")
        finite(config.min_score, "min_score")
        self.name = planner
        """The wrapped planner's registered name."""
        self.config = config
        self._next: Planner | None = _build(planner, config)
        self._started = False

    # ------------------------------------------------------------------ task

    def start(self, prior_map: Any, candidates: Sequence[Candidate], k_m: float | None = None, k_error: KErrorModel = "uniform",
              anchored: bool = False) -> None:
        """Begin a task: the prior map, the PVP candidates and K (for candidates without their own).

        ``k_error`` says what K means (:attr:`~alcon.sim.prior.Prior.k_error`): ``uniform`` in the
        disk, or ``gaussian``, the 95% radius of a SLAM's covariance. ``anchored`` says whether the
        prior is exact where the robot starts, its error growing along the route that made it (a
        SLAM's own map, :attr:`~alcon.sim.prior.Prior.anchored`), or drifted alike everywhere.
        Everything of an earlier task is forgotten; the planner is built afresh.
        """
        k_error = k_error_model(k_error, "k_error")
        anchored = prior_anchored(anchored, "anchored")
        prior = read_occupancy(prior_map, "prior map")
        if isinstance(candidates, Candidate):
            candidates = [candidates]
        if isinstance(candidates, (str, bytes, Mapping)) or not isinstance(candidates, Sequence):
            fix = "[Candidate(**it)]" if isinstance(candidates, Mapping) else "[Candidate(x, y, label, k_m), ...]"
            raise AlconError(f"candidates must be a list of Candidate, got a {type(candidates).__name__}: pass {fix}")
        cands = list(candidates)
        if not cands:
            raise AlconError("at least one PVP candidate is needed")
        default_k = None if k_m is None else finite(k_m, "K")
        points, labels, ks = [], [], []
        for i, c in enumerate(cands):
            if not isinstance(c, Candidate):
                fix = ": make it with Candidate(**it)" if isinstance(c, Mapping) else ""
                raise AlconError(f"candidate {i} must be a Candidate, got {type(c).__name__}{fix}")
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
        self._k_error: KErrorModel = k_error
        self._anchored = anchored
        self._map = PlanningMap(self.config.planning_resolution_m, self.config.frame_margin_m)
        self._views = PoseViews(self.config.robot)
        self._prior: Prior | None = None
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
        self._views.observe(pose, stamp)

    # ------------------------------------------------------------------ decisions

    def step(self, internal_map: Any, pose: Pose, detections: Iterable[ObjectDetection] = (),
             poses: Iterable[Pose] = ()) -> Waypoint:
        """The next waypoint, given the internal map, the robot's pose, the detections so far and,
        optionally, the view poses since the last step (instead of :meth:`observe`)."""
        self._need_start()
        m = read_occupancy(internal_map, "internal map")
        p = read_pose(pose)
        if not m.contains_xy(p[0], p[1]):
            (x0, y0), (x1, y1) = extent_xy(m.frame)
            raise AlconError(f"pose ({p[0]:g}, {p[1]:g}) lies outside the internal map ({x0:g}..{x1:g}, {y0:g}..{y1:g} m)")
        history = read_history(poses, m)
        dets = _detections(detections)
        # Validated: from here on the state changes.
        self._fit_frame(m)
        self._map.update(m)
        plan = self._map.grid
        assert plan is not None and self._prior is not None
        self._views.add(plan.frame, history, p, m)
        cell = plan.world_to_cell((p[0], p[1]))
        robot = (int(cell[0]), int(cell[1]))
        obs = Observation(
            internal=plan,
            window=self._map.known.window(),
            cell=robot,
            world_xy=(p[0], p[1]),
            yaw_rad=p[2],
            detections=tuple(self._to_detections(dets)),
            target_labels=self._labels,
            prior=self._prior,
            decision=self._steps,
            visited_cells=self._views.visited_cells,
            view_distance_m=self._views.pending(plan.cells),
        )
        if self._reset_planner:
            self._planner.reset(obs, self._rng)
            self._warmup.reset(obs, self._rng)
            self._reset_planner = False
        if self._sent is not None:
            self._ledger.arrived(self._sent, robot)
        decision = Decision(obs, self.config.robot, blacklist=self._ledger.blacklist)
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
        x, y = self._map.map_cell_centre(m, goal.cell)
        look = goal.look_at_xy
        yaw = heading_rad((x, y), look) if look is not None else decision.unknown_side_yaw(goal.cell)
        return Waypoint(x, y, yaw, choice.reason, look)

    def face(self, internal_map: Any) -> float | None:
        """On arrival: the heading (rad) from the last waypoint toward the unknown space near it, on
        the internal map as it is now (within the last step's known area), or None when none is
        left near it. The map updates the module's planning grid as :meth:`step` would."""
        self._need_start()
        m = read_occupancy(internal_map, "internal map")
        if self.decision is None or self.choice is None or self.choice.subgoal is None:
            return None
        self._map.update(m)
        return self.decision.unknown_side_yaw(self.choice.subgoal.cell)

    def path_xy(self) -> NDArray[np.float64]:
        """``(n, 2)`` points (m) of the shortest path on the planning grid from the robot to the
        last waypoint: planning cell centres, the robot's first; empty when it cannot be reached."""
        self._need_start()
        if self._map.grid is None or not len(self._path):
            return np.zeros((0, 2))
        return self._map.frame.cell_to_world(self._path)

    def goal_failed(self) -> bool:
        """The robot could not reach the last waypoint (its base aborted it, or made no progress):
        its subgoal is given up on, as explore_lite blacklists a goal, so no frontier cluster near
        it is proposed again (SPEC §4.9), and the next step does not count the drive as an
        arrival. Returns whether there was a subgoal to give up on (none after a ``done`` step, nor
        twice for one step). The blacklist skips frontier clusters: a subgoal that is no
        frontier's (a belief visit, a detected object) may be chosen again."""
        self._need_start()
        if self._sent is None:
            return False
        self._ledger.give_up(self._sent)
        self._sent = None
        return True

    # ------------------------------------------------------------------ what it thinks

    def frontiers_xy(self) -> list[FrontierXY]:
        """The last step's frontier clusters the planners could choose from (reachable, long
        enough, away from given-up subgoals), in the maps' frame; empty before the first step."""
        self._need_start()
        if self.decision is None:
            return []
        frame = self.decision.obs.internal.frame
        out = []
        for f in self.decision.frontiers:
            gx, gy = frame.cell_to_world(f.goal)
            out.append(FrontierXY(frame.cell_to_world(f.cells), (float(gx), float(gy)), float(f.size_m)))
        return out

    def score_map_xy(self) -> WorldGrid | None:
        """The wrapped planner's score map at the last step (SPEC §8; 0..255 per planning cell),
        or None before the first step or when the planner has none (``nf``, ``rf``)."""
        self._need_start()
        if self.decision is None:
            return None
        obs = self.decision.obs
        scores = self._planner.score_map(obs)
        if scores is None:
            return None
        return WorldGrid(np.asarray(scores, dtype=np.float64), obs.internal.frame)

    def belief_xy(self) -> WorldGrid | None:
        """The wrapped planner's PVP belief at the last step (unnormalised mass per planning cell,
        over the window it keeps), or None when the last answer carried none (all but ``alcon+``)."""
        self._need_start()
        if self.decision is None or self.choice is None or self.choice.belief is None:
            return None
        b = self.choice.belief
        frame = self.decision.obs.internal.frame
        mass = np.asarray(b.mass, dtype=np.float64)
        r0, c0 = b.offset
        origin = (frame.origin_xy[0] + c0 * frame.resolution_m, frame.origin_xy[1] + r0 * frame.resolution_m)
        return WorldGrid(mass, GridFrame((int(mass.shape[0]), int(mass.shape[1])), frame.resolution_m, origin))

    # ------------------------------------------------------------------ internals

    def _fit_frame(self, m: OccupancyMap) -> None:
        """Place the planning frame at the first step, or grow it (:meth:`PlanningMap.fit
        <alcon.world.planning_map.PlanningMap.fit>`); the prior and the view record follow it, and a
        grown frame moves the ledger and starts the planner afresh."""
        first = self._map.grid is None
        shift = self._map.fit(m, self._prior_map)
        if shift is None:
            return
        if not first:
            warnings.warn("the internal map outgrew the planning frame: the frame grew and the planner starts afresh", stacklevel=3)
        frame = self._map.frame
        self._prior = Prior(Grid(self._map.resample(self._prior_map), frame), self._predictions, self._k, self._k_error, self._anchored)
        self._views.place(frame, shift)
        if first:
            return
        dr, dc = shift
        self._ledger = self._ledger.shifted(dr, dc)
        self._sent = None if self._sent is None else (self._sent[0] + dr, self._sent[1] + dc)
        self._planner = _build(self.name, self.config)
        self._warmup = RandomFrontier()
        self._reset_planner = True

    def _to_detections(self, dets: list[ObjectDetection]) -> list[Detection]:
        """The detections as the planners read them, each instance with a stable id."""
        plan = self._map.frame
        out = []
        for d in dets:
            if d.score is not None and d.score < self.config.min_score:
                continue
            if d.id is not None:
                key: tuple[Any, ...] = (d.kind, "id", int(d.id))
            elif d.kind == "room":
                key = (d.kind, d.label)
            else:
                c = plan.world_to_cell(d.center_xy)
                key = (d.kind, d.label, int(c[0]), int(c[1]))
            if key not in self._ids:
                self._ids[key] = int(d.id) if d.id is not None else -1 - len(self._ids)
                self._first_seen[key] = self._steps
            cx, cy = d.center_xy
            sx, sy = d.size_xy
            out.append(Detection(d.label, (float(cx), float(cy)), (float(sx), float(sy)), d.kind, self._ids[key], self._first_seen[key]))
        return out


# ----------------------------------------------------------------------------------------- client


def play_episode(sim: Simulation, planner: WaypointPlanner) -> list[float]:
    """Play one LD-ALC episode with the simulator as the module's client; returns each step's time (ms).

    The robot side is the stepper's (:class:`~alcon.planners.episode.RobotSide`), as in ``alcon
    ros-sim``: the start scan; then at each decision the internal map (as a ``RosMap``), the view
    poses since the last step, the robot's pose and every detection so far go to
    :meth:`WaypointPlanner.step`, and the robot executes the waypoint
    (:meth:`~alcon.planners.episode.RobotSide.execute_waypoint`: its own path on its own map,
    facing the look-at point or the unknown side on arrival, the look-around where a frontier
    stays open after an earlier visit, two idle decisions ending the episode). With
    ``warmup_decisions`` and ``seed`` set as :func:`~alcon.eval.runner.run_episode` sets the
    protocol's phase 1 and planner stream, the episode is the direct path's.
    """
    prior = sim.prior
    candidates = [Candidate(float(x), float(y), t.label, float(k))
                  for (x, y), k, t in zip(prior.predictions_xy, prior.k_m, sim.spec.targets, strict=True)]
    planner.start(grid_to_rosmap(prior.grid), candidates, k_error=prior.k_error, anchored=prior.anchored)
    robot = RobotSide(sim)
    robot.start()
    fed = 0
    times_ms: list[float] = []
    while not robot.done:
        # Yaws as a robot reports them (a quaternion's, in [-π, π)): the simulator's start scan turns past 2π.
        poses = [(x, y, float(wrap_rad(yaw))) for x, y, yaw in sim.view_poses[fed:]]
        fed = len(sim.view_poses)
        detections = [ObjectDetection(d.label, d.center_xy, d.size_xy, kind=d.kind, id=d.source_id)  # type: ignore[arg-type]
                      for d in sim.detector.all]
        xy = sim.world_xy
        t0 = time.perf_counter()
        waypoint = planner.step(grid_to_rosmap(sim.internal.grid), (float(xy[0]), float(xy[1]), float(wrap_rad(sim.yaw_rad))),
                                detections, poses)
        times_ms.append((time.perf_counter() - t0) * 1e3)
        robot.execute_waypoint((waypoint.x, waypoint.y), waypoint.look_at_xy)
    return times_ms
