"""The planner node's logic, without a transport (SPEC §14).

A ROS node hands every message it receives, converted (:mod:`alcon.ros.messages`), to an
:class:`Inbox`; a worker thread takes jobs from it and runs them on a :class:`PlannerCore`, the
:class:`~alcon.planners.waypoint.WaypointPlanner` of the current task, and publishes what comes
back. Nothing here, nor in the conversions, imports ROS (the tests check it without ``rospy`` and
``genpy``), so a ROS 2 node would be the same thin layer over these two.

**When to step.** A step replans on a new internal map, when the robot reaches its goal, and on a
timer (``replan_period_s``; 0 turns it off). ROS does not order messages across topics, so a step
is taken on a consistent snapshot:

* **a new internal map** stamped T: the step waits, up to ``sync_timeout_s``, until a pose and a
  detection set stamped T or later have arrived. Every pose stamped up to T is a view, in stamp
  order; the latest of them is the step's pose. Later poses wait for the next step;
* **the goal reached** (a pose stamped after the goal, within ``goal_tolerance_m`` of it): the step
  waits, up to ``sync_timeout_s``, for an internal map stamped at or after that pose, and is then
  the map's step; else it goes ahead on the last map with every pose so far;
* **the goal ended** without reaching it (the move_base action's result: aborted, preempted,
  rejected, recalled or lost, or no progress for ``progress_timeout_s``, :class:`ProgressWatch`):
  a step on the last map with every pose so far, at once, unless one such step was already taken
  since the last map (a base that refuses every goal is not asked again and again); else the next
  step is the map's or the timer's. A goal that failed (aborted, no progress) is given up on first
  (:meth:`~alcon.planners.waypoint.WaypointPlanner.goal_failed`); a goal that succeeded changes
  nothing: the robot's next internal map is the step;
* **the timer**: no step for ``replan_period_s``: a step on the last map with every pose so far.

**Tasks.** A task (the PVP candidates) starts with the newest prior map; it waits, up to
``sync_timeout_s``, for a prior map stamped at or after its own stamp, so that a publisher that
sends both (``alcon ros-sim``) is never paired with an older map; without any prior map it waits
for one. Poses, detections and internal maps stamped before a task belong to the one before it.
A message with the stamp of the one it repeats (a latched topic after a reconnection) is ignored.

**What the planner thinks** (:meth:`PlannerCore.view`): after a step, the parts a display asks for
(:data:`VIEWS`), as the plain values of :mod:`alcon.ros.messages`.
"""

from __future__ import annotations

import bisect
import contextlib
import math
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from alcon.errors import AlconError
from alcon.planners.registry import PLANNERS
from alcon.planners.waypoint import Candidate, ObjectDetection, Pose, WaypointPlanner
from alcon.ros.messages import (
    DisplayMarker,
    MarkerUpdate,
    candidate_marker_fields,
    cell_class_at,
    frontier_marker_fields,
    map_geometry,
    percent_map,
)
from alcon.semantics.score_map import SCORE_MAX
from alcon.sim.episodes import EpisodeConfig
from alcon.sim.prior import KErrorModel, k_error_model, prior_anchored
from alcon.world.grid import FREE, OCCUPIED
from alcon.world.map_io import RosMap

Log = Callable[[str, str], None]
"""Where the core's lines go: ``log(level, line)``, level ``"info"``, ``"warn"`` or ``"debug"``."""


@dataclass(frozen=True)
class Topics:
    """Topic names (relative: in the root namespace ``map`` is ``/map``)."""

    map: str = "map"
    """In: the prior map (``nav_msgs/OccupancyGrid``)."""
    internal_map: str = "alcon/internal_map"
    """In: the internal map (``nav_msgs/OccupancyGrid``)."""
    pose: str = "alcon/pose"
    """In: the robot's poses, every view's (``geometry_msgs/PoseStamped``)."""
    detections: str = "alcon/detections"
    """In: the detections (``visualization_msgs/MarkerArray``)."""
    candidates: str = "alcon/candidates"
    """In: the task, the PVP candidates (``geometry_msgs/PoseArray``)."""
    goal: str = "move_base_simple/goal"
    """Out: each waypoint (``geometry_msgs/PoseStamped``)."""
    status: str = "alcon/status"
    """Out: each step's reason (``std_msgs/String``)."""
    look_at: str = "alcon/look_at"
    """Out: the point to face on arrival, with every goal (``geometry_msgs/PointStamped``; x, y, z NaN: none)."""


@dataclass(frozen=True)
class DisplayTopics:
    """Topic names of what the planner thinks, for RViz (published only while subscribed)."""

    frontiers: str = "alcon/frontiers"
    """The frontier clusters and their subgoals (``visualization_msgs/MarkerArray``)."""
    candidates_viz: str = "alcon/candidates_viz"
    """The predicted PVPs with their K circles (``visualization_msgs/MarkerArray``)."""
    score_map: str = "alcon/score_map"
    """The planner's score map, 0..100 (``nav_msgs/OccupancyGrid``; TFP-based planners)."""
    belief: str = "alcon/belief"
    """The PVP belief, 0..100 of its peak (``nav_msgs/OccupancyGrid``; ``alcon+``)."""
    path: str = "alcon/path"
    """The path to the goal on the planning grid (``nav_msgs/Path``)."""


VIEWS: tuple[str, ...] = tuple(DisplayTopics.__dataclass_fields__)
"""The parts of :class:`PlannerView`, by the name of their topic field."""


@dataclass(frozen=True)
class TaskOptions:
    """The planner a task runs (the node's parameters ``~planner``, ``~seed``, ...)."""

    planner: str = "alcon+"
    """A registered planner name (not an oracle)."""
    seed: int | tuple[int, ...] | None = None
    """Seed of the planner's stream; None: fresh entropy."""
    warmup_decisions: int = 0
    """Steps decided by the random-frontier planner first (the LD-ALC protocol's phase 1: 5)."""
    k_max_m: float = EpisodeConfig().k_max_m
    """The top of the K range (the ``linear`` w_ALC rule)."""
    k_error: KErrorModel = "uniform"
    """What the candidates' K means (``~candidate_k_error``; :attr:`~alcon.sim.prior.Prior.k_error`)."""
    anchored: bool = False
    """Whether the prior is exact where the robot starts (``~candidate_anchored``; :attr:`~alcon.sim.prior.Prior.anchored`)."""


def task_options(planner: Any, seed: Any, warmup_decisions: Any, k_max_m: Any, k_error: Any = "uniform",
                 anchored: Any = False) -> TaskOptions:
    """Options from parameter values (a seed may be an int or a list of ints), validated."""
    if not isinstance(planner, str) or planner.strip() not in PLANNERS:
        raise AlconError(f"unknown planner {planner!r}; planners are {', '.join(PLANNERS)}")
    if seed is not None and seed != "":
        if isinstance(seed, bool) or not (isinstance(seed, int) or (isinstance(seed, Sequence) and not isinstance(seed, str)
                                                                    and all(isinstance(s, int) and not isinstance(s, bool) for s in seed))):
            raise AlconError(f"the seed must be an int or a list of ints, got {seed!r}")
        if (seed < 0) if isinstance(seed, int) else any(s < 0 for s in seed):
            raise AlconError(f"the seed must not be negative, got {seed!r}")
    if isinstance(warmup_decisions, bool) or not isinstance(warmup_decisions, int) or warmup_decisions < 0:
        raise AlconError(f"warmup_decisions must be an int >= 0, got {warmup_decisions!r}")
    try:
        k_max = float(k_max_m)
    except (TypeError, ValueError):
        k_max = math.nan
    if not math.isfinite(k_max) or k_max < 0:
        raise AlconError(f"k_max_m must be a number >= 0 (m), got {k_max_m!r}")
    s: int | tuple[int, ...] | None = None if seed is None or seed == "" else seed if isinstance(seed, int) else tuple(seed)
    return TaskOptions(planner.strip(), s, warmup_decisions, k_max, k_error_model(k_error, "candidate_k_error"),
                       prior_anchored(anchored, "candidate_anchored"))


@dataclass(frozen=True)
class SyncConfig:
    """When the node steps (see the module's docstring)."""

    sync_timeout_s: float = 1.0
    """How long a step waits for the inputs stamped up to its map (and a task for its prior map)."""
    replan_period_s: float = 5.0
    """A step when none was taken for this long; 0: no timer."""
    goal_tolerance_m: float = 0.2
    """A pose this close to the goal has reached it (the protocol's 2 cells of 0.1 m)."""


@dataclass(frozen=True, eq=False)
class Task:
    """The task: the PVP candidates and the planner to run."""

    stamp: int
    """The task's stamp (ns)."""
    candidates: tuple[Candidate, ...]
    options: TaskOptions = TaskOptions()


@dataclass(frozen=True, eq=False)
class StartJob:
    """Start a task on a prior map."""

    task: Task
    prior: RosMap


@dataclass(frozen=True, eq=False)
class StepJob:
    """One step's snapshot."""

    stamp: int
    """The internal map's stamp (ns): the goal's."""
    frame_id: str
    """The internal map's frame: the goal's."""
    internal: RosMap
    views: tuple[Pose, ...]
    """The view poses since the last step, in stamp order."""
    pose: Pose
    """The robot's pose: the latest stamped up to the map."""
    detections: tuple[ObjectDetection, ...]
    trigger: Literal["map", "reached", "timer", "result"]
    failed_goal: int | None = None
    """The number (:attr:`Goal.seq`) of a goal that failed before this step: given up on first."""


Job = StartJob | StepJob


@dataclass(frozen=True)
class Goal:
    """A goal to publish."""

    stamp: int
    """The stamp of the internal map it was planned on (ns)."""
    frame_id: str
    xy: tuple[float, float]
    yaw_rad: float
    """The waypoint's heading; else from the robot toward the goal; else the robot's own."""
    look_at_xy: tuple[float, float] | None
    """The point to face on arrival; None: none in particular (the robot faces the unknown side)."""
    seq: int = 0
    """The goal's number: 1, 2, ... within the node's run (the action's results name it)."""


@dataclass(frozen=True)
class Output:
    """What a step publishes: the goal (None when refused) and the status line."""

    goal: Goal | None
    status: str
    """The waypoint's reason (``frontier``, ``approach target``, ``belief``, ``route``, ``recovery``, ``done``),
    or ``refused`` when the module's answer could not be sent."""


def task_stamp(stamp: int) -> str:
    """How the node tells which task it runs (its parameter ``~task_stamp``): the task's stamp as
    ``"secs.nanosecs"`` (an XML-RPC int has 32 bits)."""
    return f"{stamp // 1_000_000_000}.{stamp % 1_000_000_000:09d}"


def _fmt_stamp(stamp: int) -> str:
    return f"{stamp / 1e9:.3f}"


@dataclass
class _Map:
    stamp: int
    frame_id: str
    map: RosMap
    arrived: float


class Inbox:
    """The node's inputs between steps, thread safe: callbacks put, the worker takes."""

    def __init__(self, sync: SyncConfig = SyncConfig(), topics: Topics = Topics(), log: Log = lambda level, line: None,
                 clock: Callable[[], float] = time.monotonic):
        """``clock`` (s, monotonic) times the waits."""
        self.sync, self.topics, self.log, self.clock = sync, topics, log, clock
        self._cv = threading.Condition()
        self._prior: tuple[int, RosMap] | None = None
        self._pending: tuple[Task, float] | None = None
        self._task: Task | None = None
        self._map: _Map | None = None
        self._map_seq = 0
        self._used_seq = 0
        self._poses: list[tuple[int, Pose]] = []
        self._used_pose = -1
        self._last_pose: Pose | None = None
        self._markers: dict[tuple[str, int], tuple[int, ObjectDetection]] = {}
        self._det_stamp: int | None = None
        self._goal: tuple[int, tuple[float, float]] | None = None
        self._goal_seq: int | None = None
        self._ended: tuple[int, bool] | None = None
        self._replanned = False
        self._reach: tuple[int, float] | None = None
        self._last_step = clock()
        self._said: set[str] = set()

    # ------------------------------------------------------------------ put (callbacks)

    def put_prior(self, stamp: int, m: RosMap) -> None:
        with self._cv:
            if self._prior is not None and self._prior[0] == stamp:
                return
            if self._task is not None and self._pending is None:
                self.log("info", f"{self.topics.map}: a new prior map ({m.width} x {m.height} cells); the next task starts on it")
            self._prior = (stamp, m)
            self._cv.notify_all()

    def put_task(self, task: Task) -> None:
        with self._cv:
            if (self._task is not None and self._task.stamp == task.stamp) or (
                    self._pending is not None and self._pending[0].stamp == task.stamp):
                return
            if self._prior is None:
                self.log("warn", f"{self.topics.candidates}: a task arrived before any prior map on {self.topics.map}; "
                                 "it starts when the map arrives")
            self._pending = (task, self.clock())
            self._cv.notify_all()

    def put_map(self, stamp: int, frame_id: str, m: RosMap) -> None:
        with self._cv:
            old = self._map
            if old is not None and stamp <= old.stamp:
                if stamp < old.stamp:
                    self.log("debug", f"{self.topics.internal_map}: a map older than the last one; ignored")
                return
            if old is not None and map_geometry(old.map) != map_geometry(m):
                self.log("info", f"{self.topics.internal_map}: the map is now {m.width} x {m.height} cells of {m.resolution:g} m "
                                 f"at ({m.origin[0]:g}, {m.origin[1]:g}) (was {old.map.width} x {old.map.height} at "
                                 f"({old.map.origin[0]:g}, {old.map.origin[1]:g})); planning goes on on the new map")
            self._map = _Map(stamp, frame_id, m, self.clock())
            self._map_seq += 1
            self._cv.notify_all()

    def put_pose(self, stamp: int, pose: Pose) -> None:
        with self._cv:
            if stamp <= self._used_pose:
                self.log("debug", f"{self.topics.pose}: a pose stamped {_fmt_stamp(stamp)}, before the last step's; ignored")
                return
            stamps = [s for s, _ in self._poses]
            self._poses.insert(bisect.bisect_right(stamps, stamp), (stamp, pose))
            if self._goal is not None and self._reach is None and stamp > self._goal[0]:
                gx, gy = self._goal[1]
                if math.hypot(pose[0] - gx, pose[1] - gy) <= self.sync.goal_tolerance_m:
                    self._reach = (stamp, self.clock())
            self._cv.notify_all()

    def put_markers(self, updates: Sequence[MarkerUpdate]) -> None:
        with self._cv:
            for u in updates:
                if u.action == "clear":
                    self._markers.clear()
                elif u.action == "delete":
                    self._markers.pop(u.key, None)
                elif u.detection is not None:
                    self._markers[u.key] = (u.stamp, u.detection)
                self._det_stamp = u.stamp if self._det_stamp is None else max(self._det_stamp, u.stamp)
            self._cv.notify_all()

    def goal_ended(self, seq: int, failed: bool) -> bool:
        """Goal ``seq`` ended without reaching it (``failed``: aborted, or no progress); whether it
        is the goal being driven to (else it is an older one's news, and ignored)."""
        with self._cv:
            if self._goal_seq is None or seq != self._goal_seq:
                return False
            self._ended = (seq, failed)
            self._goal = self._goal_seq = self._reach = None
            self._cv.notify_all()
            return True

    # ------------------------------------------------------------------ take (the worker)

    def wait(self, timeout_s: float) -> None:
        """Block until an input arrives or ``timeout_s`` passes."""
        with self._cv:
            self._cv.wait(timeout_s)

    def take(self) -> Job | None:
        """The next job, when one is due and its inputs are there (or waited for long enough)."""
        with self._cv:
            now = self.clock()
            timeout = self.sync.sync_timeout_s
            if self._pending is not None:
                return self._start(now)
            if self._task is None or self._map is None:
                return None
            m = self._map
            if self._map_seq > self._used_seq:
                newest = self._poses[-1][0] if self._poses else None
                missing = [name for name, have in (("poses", newest is not None and newest >= m.stamp),
                                                   ("detections", self._det_stamp is not None and self._det_stamp >= m.stamp))
                           if not have]
                if missing:
                    if now - m.arrived < timeout:
                        return None
                    self._say_once("sync " + " ".join(missing), "info",
                                   f"{self.topics.internal_map}: a step went ahead without the {' and '.join(missing)} stamped up to "
                                   f"its map (waited {timeout:g} s); said once")
                self._replanned = False
                return self._snapshot(m.stamp, "map", now)
            if self._ended is not None and not self._replanned:
                self._replanned = True
                return self._snapshot(self._poses[-1][0] if self._poses else self._used_pose, "result", now)
            if self._reach is not None and now - self._reach[1] >= timeout:
                return self._snapshot(self._poses[-1][0] if self._poses else self._used_pose, "reached", now)
            period = self.sync.replan_period_s
            if period > 0 and now - self._last_step >= period:
                return self._snapshot(self._poses[-1][0] if self._poses else self._used_pose, "timer", now)
            return None

    def done(self, job: Job, output: Output | None) -> None:
        """What the worker made of ``job``: the goal now being driven to (for the reached trigger)."""
        with self._cv:
            if isinstance(job, StepJob):
                goal = None if output is None else output.goal
                driving = goal is not None and output is not None and output.status != "done"
                self._goal = (goal.stamp, goal.xy) if driving and goal is not None else None
                self._goal_seq = goal.seq if driving and goal is not None else None
                if goal is not None:
                    self._ended = None  # news of an older goal that came during the step
                self._reach = None
                self._last_step = self.clock()

    def _start(self, now: float) -> StartJob | None:
        assert self._pending is not None
        task, arrived = self._pending
        if self._prior is None:
            return None
        if self._prior[0] < task.stamp and now - arrived < self.sync.sync_timeout_s:
            return None
        self._pending, self._task = None, task
        self._poses = [p for p in self._poses if p[0] >= task.stamp]
        self._used_pose = task.stamp - 1
        self._last_pose = None
        self._markers = {k: v for k, v in self._markers.items() if v[0] >= task.stamp}
        if self._map is not None and self._map.stamp < task.stamp:
            self._used_seq = self._map_seq
        self._goal = self._goal_seq = self._ended = self._reach = None
        self._replanned = False
        self._last_step = now
        return StartJob(task, self._prior[1])

    def _snapshot(self, cutoff: int, trigger: Literal["map", "reached", "timer", "result"], now: float) -> StepJob | None:
        assert self._map is not None
        m = self._map
        i = bisect.bisect_right([s for s, _ in self._poses], cutoff)
        taken, self._poses = self._poses[:i], self._poses[i:]
        self._used_pose = max(self._used_pose, cutoff)
        self._used_seq = self._map_seq
        self._reach = None
        self._last_step = now
        views = [p for _, p in taken]
        if views:
            pose = views.pop()
        elif self._last_pose is not None:
            pose = self._last_pose
        else:
            self._say_once("no pose", "warn", f"{self.topics.pose}: no robot pose yet; no step until one arrives")
            return None
        self._last_pose = pose
        detections = tuple(d for _, d in self._markers.values())
        failed = self._ended[0] if self._ended is not None and self._ended[1] else None
        self._ended = None
        return StepJob(m.stamp, m.frame_id, m.map, tuple(views), pose, detections, trigger, failed)

    def _say_once(self, key: str, level: str, line: str) -> None:
        if key not in self._said:
            self._said.add(key)
            self.log(level, line)


_HIDDEN = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)
"""The warnings Python shows no one by default."""


@contextlib.contextmanager
def own_warnings() -> Iterator[list[str]]:
    """The warnings this thread raises inside the block, each time, but those Python hides by default
    (a socket that another thread left to the garbage collector is no news of the planner's).
    Python's warning filters are one for the process, and the node's ROS threads run on
    meanwhile: their warnings are not the planner's; they are shown as ever."""
    me = threading.get_ident()
    caught: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        show = warnings.showwarning

        def hook(message: Warning | str, category: type[Warning], filename: str, lineno: int, file: Any = None,
                 line: str | None = None) -> None:
            if issubclass(category, _HIDDEN):
                return
            if threading.get_ident() == me:
                caught.append(str(message))
            else:
                show(message, category, filename, lineno, file, line)

        warnings.showwarning = hook
        yield caught


PROGRESS_M: float = 0.01
"""[ours] What counts as progress: the base this much nearer the goal than it ever was."""


class ProgressWatch:
    """Whether the base makes progress toward the goal (explore_lite's ``progress_timeout``), thread
    safe: the goal is progress when it is sent, and so is feedback that brings the base
    :data:`PROGRESS_M` nearer than it ever was, or within ``tolerance_m`` of the goal (it has
    arrived and is finishing, e.g. turning)."""

    def __init__(self, timeout_s: float, tolerance_m: float, clock: Callable[[], float] = time.monotonic):
        """``timeout_s``: how long without progress is a failure (0: never); ``clock`` (s, monotonic)."""
        self.timeout_s, self.tolerance_m, self.clock = timeout_s, tolerance_m, clock
        self._lock = threading.Lock()
        self._goal: tuple[int, tuple[float, float]] | None = None
        self._best_m = math.inf
        self._since = 0.0

    def start(self, seq: int, xy: tuple[float, float]) -> None:
        """Goal ``seq`` at ``xy`` was sent. The same point sent again (a replan to the same goal) keeps
        its record, so resending a goal is no progress."""
        with self._lock:
            same = self._goal is not None and math.hypot(xy[0] - self._goal[1][0], xy[1] - self._goal[1][1]) < 1e-6
            if not same:
                self._best_m, self._since = math.inf, self.clock()
            self._goal = (seq, (float(xy[0]), float(xy[1])))

    def feed(self, seq: int, xy: tuple[float, float]) -> None:
        """Feedback on goal ``seq``: the base at ``xy``."""
        with self._lock:
            if self._goal is None or seq != self._goal[0]:
                return
            gx, gy = self._goal[1]
            d = math.hypot(xy[0] - gx, xy[1] - gy)
            if d < self._best_m - PROGRESS_M or d <= self.tolerance_m:
                self._since = self.clock()
            self._best_m = min(self._best_m, d)

    def stop(self) -> None:
        """No goal is being driven to."""
        with self._lock:
            self._goal = None

    def stalled(self) -> int | None:
        """The goal that made no progress for ``timeout_s`` (and is no longer watched), or None."""
        with self._lock:
            if self._goal is None or self.timeout_s <= 0 or self.clock() - self._since < self.timeout_s:
                return None
            seq, self._goal = self._goal[0], None
            return seq


@dataclass(frozen=True, eq=False)
class PlannerView:
    """What the planner thinks after a step, for display: the parts asked for (else None)."""

    frontiers: list[DisplayMarker] | None = None
    """The frontier clusters' markers (:func:`~alcon.ros.messages.frontier_marker_fields`)."""
    candidates_viz: list[DisplayMarker] | None = None
    """The PVP candidates' markers (:func:`~alcon.ros.messages.candidate_marker_fields`)."""
    score_map: RosMap | None = None
    """The score map, 0..100 for 0..255 (None: the planner has none)."""
    belief: RosMap | None = None
    """The PVP belief, 0..100 of its peak (None: the planner has none)."""
    path: list[tuple[float, float]] | None = None
    """The path's points (m), from the robot to the goal; empty when there is none."""


class PlannerCore:
    """The current task's :class:`WaypointPlanner`; only the worker thread calls it."""

    def __init__(self, topics: Topics = Topics(), log: Log = lambda level, line: None):
        self.topics = topics
        self.log = log
        self.planner: WaypointPlanner | None = None
        """The current task's module; None before a task, or when its start was refused."""
        self._task: Task | None = None
        self._seq = 0
        self._last_seq: int | None = None  # the goal of the planner's last step, if one was sent

    def run(self, job: Job) -> Output | None:
        if isinstance(job, StartJob):
            self._start(job)
            return None
        return self._step(job)

    def view(self, wanted: Sequence[str]) -> PlannerView:
        """The parts of what the planner thinks that are ``wanted`` (names of :data:`VIEWS`), after
        the last step; a part it has none of is None (and so is every part before a task)."""
        p = self.planner
        if p is None or self._task is None:
            return PlannerView()
        parts: dict[str, Any] = {}
        if "candidates_viz" in wanted:
            parts["candidates_viz"] = candidate_marker_fields(self._task.candidates)
        if p.decision is not None:
            if "frontiers" in wanted:
                parts["frontiers"] = frontier_marker_fields(p.frontiers_xy(), p.decision.obs.internal.frame.resolution_m)
            if "score_map" in wanted:
                score = p.score_map_xy()
                parts["score_map"] = None if score is None else percent_map(score, SCORE_MAX)
            if "belief" in wanted:
                belief = p.belief_xy()
                parts["belief"] = None if belief is None else percent_map(belief)
            if "path" in wanted:
                parts["path"] = [(float(x), float(y)) for x, y in p.path_xy()]
        return PlannerView(**parts)

    def _start(self, job: StartJob) -> None:
        o = job.task.options
        self.planner = None
        self._task = None
        self._last_seq = None
        try:
            planner = WaypointPlanner(o.planner, seed=o.seed, warmup_decisions=o.warmup_decisions, k_max_m=o.k_max_m)
            planner.start(job.prior, list(job.task.candidates), k_error=o.k_error, anchored=o.anchored)
        except AlconError as err:
            self.log("warn", f"{self.topics.candidates}: the task was not started: {err}")
            return
        self.planner = planner
        self._task = job.task
        labels = ", ".join(c.label for c in job.task.candidates)
        self.log("info", f"task: {len(job.task.candidates)} candidate(s) ({labels}); planner {o.planner}, seed {o.seed}, "
                         f"{o.warmup_decisions} warm-up decision(s)")

    def _step(self, job: StepJob) -> Output | None:
        if self.planner is None:
            return None
        if job.failed_goal is not None and job.failed_goal == self._last_seq:
            self.planner.goal_failed()
        m = job.internal
        views = [v for v in job.views if cell_class_at(m, (v[0], v[1])) is not None]
        if len(views) < len(job.views):
            self.log("warn", f"{self.topics.pose}: {len(job.views) - len(views)} view pose(s) outside the internal map; ignored")
        with own_warnings() as caught:
            try:
                wp = self.planner.step(m, job.pose, job.detections, views)
            except AlconError as err:
                self.log("warn", f"{self.topics.internal_map}: no step on the map stamped {_fmt_stamp(job.stamp)}: {err}")
                return None
        self._last_seq = None
        for w in caught:
            self.log("warn", f"planner: {w}")
        xy = (float(wp.x), float(wp.y))
        cls = cell_class_at(m, xy)
        ok = cls is not None and cls != OCCUPIED if wp.reason == "done" else cls == FREE
        if not ok:
            where = "outside the internal map" if cls is None else "on an obstacle" if cls == OCCUPIED else "on unknown space"
            self.log("warn", f"{self.topics.goal}: a {wp.reason} goal at ({xy[0]:.2f}, {xy[1]:.2f}) m lies {where}; not sent")
            return Output(None, "refused")
        if wp.yaw is not None:
            yaw = float(wp.yaw)
        elif math.hypot(xy[0] - job.pose[0], xy[1] - job.pose[1]) > 1e-9:
            yaw = math.atan2(xy[1] - job.pose[1], xy[0] - job.pose[0])
        else:
            yaw = job.pose[2]
        look = None if wp.look_at_xy is None else (float(wp.look_at_xy[0]), float(wp.look_at_xy[1]))
        self._seq += 1
        self._last_seq = self._seq
        return Output(Goal(job.stamp, job.frame_id, xy, yaw, look, self._seq), wp.reason)
