"""One benchmark episode's robot side, played against a planner node over ROS (``alcon ros-sim``).

:class:`EpisodeRobot` is the episode with the benchmark's meaning of the options: episode ``I`` of
``RunConfig((workspace,), seed)`` (:func:`~alcon.eval.runner.episode_spec`), the simulator's stream
``[seed, I, 1]``, and the protocol's own robot side (:meth:`~alcon.planners.episode.RobotSide.execute_waypoint`,
as :func:`~alcon.planners.waypoint.play_episode` has it: driving on its own map, bumps, views every
0.25 m, facing the look-at point or the unknown side on arrival, the "reached twice" scan, the
budget). What it sends is what a robot stack has (SPEC §14): the prior
map and the task, then at each decision every view pose since the last, the pose, the detections
so far and the internal map. :func:`play` runs the loop over any :class:`Link`; over ROS,
:class:`~alcon.ros.action_link.ActionLink` is a robot stack's interface (tf and the ``move_base``
action) and :class:`RosLink` the topic one (:func:`open_link` picks by :attr:`SimConfig.interface`).
The planner node gets the benchmark's planner stream ``[seed, I, 2]`` and phase 1 through its
parameters, so the row is the benchmark's row (bar ``decision_ms_median``, here the round trip from
sending the map to receiving the goal).
"""

from __future__ import annotations

import math
import re
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, Literal, Protocol

from alcon.errors import AlconError
from alcon.eval.rows import EpisodeRow
from alcon.eval.runner import RunConfig, episode_row, episode_simulation, episode_spec
from alcon.planners.episode import RobotSide
from alcon.planners.waypoint import Candidate, ObjectDetection, Pose
from alcon.ros.core import DisplayTopics, TaskOptions, Topics, task_stamp
from alcon.world.map_io import RosMap, grid_to_rosmap

if TYPE_CHECKING:
    from alcon.ros.record import BagRecorder


@dataclass(frozen=True, eq=False)
class Report:
    """What the robot sends at a decision."""

    views: tuple[Pose, ...]
    """Every view pose since the last report, in order."""
    pose: Pose
    """The robot's pose now."""
    detections: tuple[ObjectDetection, ...]
    """Every detection so far."""
    internal: RosMap
    """The internal map."""


class EpisodeRobot:
    """The simulated robot of one benchmark episode, without a transport."""

    def __init__(self, config: RunConfig, episode: int):
        spec = episode_spec(config, episode)
        if spec is None:
            raise AlconError(f"episode {episode}: no solvable episode (start and target) on {', '.join(config.workspaces)}")
        self.config, self.spec = config, spec
        self.sim = episode_simulation(spec, config.episode, config.furnish_seed, config.robot, spec.sim_rng())
        self.side = RobotSide(self.sim)  # the robot's part only: the node chooses
        self._fed = 0

    def task(self) -> tuple[RosMap, list[Candidate]]:
        """The prior map and the PVP candidates, each with its K."""
        prior = self.sim.prior
        candidates = [Candidate(float(x), float(y), t.label, float(k))
                      for (x, y), k, t in zip(prior.predictions_xy, prior.k_m, self.spec.targets, strict=True)]
        return grid_to_rosmap(prior.grid), candidates

    def options(self, planner: str) -> TaskOptions:
        """The planner node's options that make its choices the benchmark's."""
        s = self.spec
        return TaskOptions(planner, (s.seed, s.episode, 2), self.config.episode.rf_decisions, self.config.episode.k_max_m,
                           self.sim.prior.k_error, self.sim.prior.anchored)

    def begin(self) -> None:
        """The start scan."""
        self.side.start()

    @property
    def done(self) -> bool:
        return self.side.done

    @property
    def pose(self) -> Pose:
        """The robot's pose now."""
        xy = self.sim.world_xy
        return float(xy[0]), float(xy[1]), float(self.sim.yaw_rad)

    def report(self) -> Report:
        sim = self.sim
        views = tuple(sim.view_poses[self._fed:])
        self._fed = len(sim.view_poses)
        detections = tuple(ObjectDetection(d.label, d.center_xy, d.size_xy, kind=d.kind, id=d.source_id)  # type: ignore[arg-type]
                           for d in sim.detector.all)
        return Report(views, self.pose, detections, grid_to_rosmap(sim.internal.grid))

    def execute(self, goal_xy: tuple[float, float], look_at_xy: tuple[float, float] | None) -> None:
        """Spend one decision on the goal, as the benchmark does."""
        self.side.execute_waypoint(goal_xy, look_at_xy)

    def row(self, planner: str, times_ms: Sequence[float]) -> EpisodeRow:
        sim = self.sim
        return episode_row(self.spec, planner, sim, sim.distance_to_goal_m(), times_ms, self.config.furnish_seed)


class Stamps:
    """Strictly increasing stamps (ns) from the wall clock."""

    def __init__(self) -> None:
        self._last = 0

    def next(self) -> int:
        self._last = max(time.time_ns(), self._last + 1000)
        return self._last


class Link(Protocol):
    """How the robot talks to the planner."""

    def send_task(self, prior: RosMap, candidates: Sequence[Candidate], options: TaskOptions, stamp: int) -> None: ...

    def send_report(self, report: Report, view_stamps: Sequence[int], stamp: int) -> None: ...

    def receive(self, stamp: int) -> tuple[tuple[float, float], tuple[float, float] | None]:
        """The goal planned on the map stamped ``stamp`` and its look-at point (None: none to face)."""
        ...


def play(robot: EpisodeRobot, link: Link, planner: str, stamps: Stamps | None = None) -> list[float]:
    """Play the episode against the planner behind ``link``; returns each decision's round trip (ms)."""
    stamps = stamps or Stamps()
    prior, candidates = robot.task()
    link.send_task(prior, candidates, robot.options(planner), stamps.next())
    robot.begin()
    times_ms: list[float] = []
    while not robot.done:
        report = robot.report()
        view_stamps = [stamps.next() for _ in report.views]
        stamp = stamps.next()
        t0 = time.perf_counter()
        link.send_report(report, view_stamps, stamp)
        goal, look = link.receive(stamp)
        times_ms.append((time.perf_counter() - t0) * 1e3)
        robot.execute(goal, look)
    return times_ms


# ----------------------------------------------------------------------------------------- over ROS

INTERFACES: tuple[str, ...] = ("action", "topic")
"""The values of :attr:`SimConfig.interface`."""

_NAME = re.compile(r"[~/]?[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*")
_FRAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_./-]*")


@dataclass(frozen=True)
class SimConfig:
    """``alcon ros-sim``'s settings: the private parameters of its node, each named as its field
    (``~interface``, ``~map_frame``, ...; the topics ``~map_topic``, ..., ``~frontiers_topic``, ... as
    :class:`~alcon.ros.core.Topics` and :class:`~alcon.ros.core.DisplayTopics` name them)."""

    topics: Topics = Topics()
    """The topics the robot and the planner node share."""
    display: DisplayTopics = DisplayTopics()
    """The planner node's display topics, recorded with ``--record``."""
    planner_node: str = "alcon"
    """The planner node's name, whose private parameters take the task's labels, K and planner."""
    interface: Literal["action", "topic"] = "action"
    """How poses go out and goals come in: ``action``, a robot stack's (tf ``map_frame -> base_frame``
    and the ``move_base`` action, :class:`~alcon.ros.action_link.ActionLink`), or ``topic``
    (``PoseStamped`` on ``topics.pose`` and ``topics.goal``, :class:`RosLink`)."""
    map_frame: str = "map"
    """The frame of everything sent, and tf's parent frame."""
    base_frame: str = "base_link"
    """The robot's frame: tf's child frame (the action interface)."""
    move_base_action: str = "move_base"
    """The ``move_base_msgs/MoveBaseAction`` the robot serves (the action interface)."""
    connect_timeout_s: float = 30.0
    """How long to wait for the planner node's topics."""
    reply_timeout_s: float = 60.0
    """How long to wait for a goal."""

    def __post_init__(self) -> None:
        if self.interface not in INTERFACES:
            raise AlconError(f"ros-sim: the interface must be one of {', '.join(INTERFACES)}, got {self.interface!r}")
        for name in ("map_frame", "base_frame"):
            value = getattr(self, name)
            if not isinstance(value, str) or not _FRAME.fullmatch(value):
                raise AlconError(f"ros-sim: {name} must be a tf frame name (letters, digits, _ . / -; not starting with '/'), "
                                 f"got {value!r}")
        if self.map_frame == self.base_frame:
            raise AlconError(f"ros-sim: map_frame and base_frame must differ, both are {self.map_frame!r}")
        for name in ("move_base_action", "planner_node"):
            value = getattr(self, name)
            if not isinstance(value, str) or not _NAME.fullmatch(value):
                raise AlconError(f"ros-sim: {name} must be a ROS name, got {value!r}")
        for name in ("connect_timeout_s", "reply_timeout_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < math.inf):
                raise AlconError(f"ros-sim: {name} must be a number > 0 (s), got {value!r}")


class RobotLink(ABC):
    """What both interfaces share (rospy; the node must be initialised): the prior map, the task,
    the detections and the internal map out, the look-at point in, and the recording of all of it
    (with ``recorder``)."""

    def __init__(self, config: SimConfig, recorder: BagRecorder | None = None):
        import rospy
        from geometry_msgs.msg import PointStamped, PoseArray
        from nav_msgs.msg import OccupancyGrid
        from rospy.numpy_msg import numpy_msg
        from visualization_msgs.msg import MarkerArray

        self.config, self.recorder = config, recorder
        self._rospy = rospy
        self._grid = numpy_msg(OccupancyGrid)
        t = config.topics
        self.prior_pub = rospy.Publisher(t.map, self._grid, queue_size=2, latch=True)
        self.task_pub = rospy.Publisher(t.candidates, PoseArray, queue_size=2, latch=True)
        self.internal_pub = rospy.Publisher(t.internal_map, self._grid, queue_size=10, latch=True)
        self.detections_pub = rospy.Publisher(t.detections, MarkerArray, queue_size=100)
        self._cv = threading.Condition()
        self._looks: dict[int, tuple[float, float] | None] = {}
        self.look_sub = rospy.Subscriber(t.look_at, PointStamped, self._on_look, queue_size=None)
        self.node = rospy.resolve_name(config.planner_node)
        """The planner node's resolved name."""
        if recorder is not None:
            for topic in (t.status, *(getattr(config.display, f.name) for f in fields(DisplayTopics))):
                recorder.listen(rospy.resolve_name(topic))

    def _ends(self) -> list[Any]:
        """The publishers and subscribers the planner node must be connected to."""
        return [self.internal_pub, self.detections_pub, self.task_pub, self.look_sub]

    def connect(self) -> None:
        """Wait until the planner node is connected to every topic (and the recorder to the node's)."""
        rospy = self._rospy
        ends = self._ends()
        deadline = time.monotonic() + self.config.connect_timeout_s
        while any(e.get_num_connections() < 1 for e in ends):
            if rospy.is_shutdown():
                raise AlconError("interrupted while waiting for the planner node")
            if time.monotonic() > deadline:
                names = ", ".join(e.resolved_name for e in ends if e.get_num_connections() < 1)
                raise AlconError(f"no planner node on {names} within {self.config.connect_timeout_s:g} s (is `alcon ros` running?)")
            time.sleep(0.02)
        if self.recorder is not None:
            missed = self.recorder.wait_connected(deadline)
            if missed:
                rospy.logwarn(f"the recording misses what came before it connected to {', '.join(missed)}")

    def _publish(self, pub: Any, msg: Any, latched: bool = False) -> None:
        pub.publish(msg)
        if self.recorder is not None:
            self.recorder.write(pub.resolved_name, msg, latched)

    def planner_name(self, planner: str | None) -> str:
        """``planner``, set as the node's planner; or the node's own."""
        if planner is not None:
            return planner
        return str(self._rospy.get_param(f"{self.node}/planner", TaskOptions().planner))

    def send_task(self, prior: RosMap, candidates: Sequence[Candidate], options: TaskOptions, stamp: int) -> None:
        from alcon.ros.ros1_messages import candidates_message, map_message

        rospy, node = self._rospy, self.node
        params: dict[str, Any] = {
            "candidate_labels": [c.label for c in candidates], "candidate_k_m": [float(c.k_m or 0.0) for c in candidates],
            "candidate_k_error": options.k_error, "candidate_anchored": options.anchored,
            "planner": options.planner, "warmup_decisions": options.warmup_decisions, "k_max_m": options.k_max_m,
        }
        if options.seed is not None:
            params["seed"] = options.seed if isinstance(options.seed, int) else list(options.seed)
        elif rospy.has_param(f"{node}/seed"):
            rospy.delete_param(f"{node}/seed")
        for name, value in params.items():
            rospy.set_param(f"{node}/{name}", value)
        frame = self.config.map_frame
        self._publish(self.prior_pub, map_message(prior, stamp, frame, self._grid), latched=True)
        self._publish(self.task_pub, candidates_message(candidates, stamp, frame), latched=True)
        # ROS does not order topics: a report sent now could reach the node before the task. Wait
        # until the node says it runs this task.
        deadline = time.monotonic() + self.config.connect_timeout_s
        while rospy.get_param(f"{node}/task_stamp", None) != task_stamp(stamp):
            if rospy.is_shutdown():
                raise AlconError("interrupted while waiting for the planner node to start the task")
            if time.monotonic() > deadline:
                raise AlconError(f"the planner node did not start the task within {self.config.connect_timeout_s:g} s "
                                 "(its log says why)")
            time.sleep(0.01)

    def _send_detections_and_map(self, report: Report, stamp: int) -> None:
        from alcon.ros.ros1_messages import detection_markers, map_message

        frame = self.config.map_frame
        self._publish(self.detections_pub, detection_markers(report.detections, stamp, frame))
        self._publish(self.internal_pub, map_message(report.internal, stamp, frame, self._grid), latched=True)

    @abstractmethod
    def send_report(self, report: Report, view_stamps: Sequence[int], stamp: int) -> None: ...

    @abstractmethod
    def receive(self, stamp: int, timeout_s: float | None = None) -> tuple[tuple[float, float], tuple[float, float] | None]:
        """The goal planned on the map stamped ``stamp`` and its look-at point; waits up to
        ``timeout_s`` (default ``reply_timeout_s``)."""

    @abstractmethod
    def finish(self, pose: Pose, stamp: int) -> None:
        """After the last goal (the robot at ``pose``, ``stamp``)."""

    def _take_look(self, stamp: int) -> tuple[float, float] | None:
        """The look-at point of ``stamp``, dropping older ones (the caller holds ``_cv``)."""
        look = self._looks.pop(stamp)
        self._looks = {s: g for s, g in self._looks.items() if s > stamp}
        return look

    def _on_look(self, msg: Any) -> None:
        from alcon.ros.messages import read_look_at

        if self.recorder is not None:
            self.recorder.write(self.look_sub.resolved_name, msg)
        try:
            stamp, xy = read_look_at(msg)
        except AlconError as err:
            self._rospy.logwarn(f"{self.look_sub.resolved_name}: {err}; ignored")
            return
        with self._cv:
            self._looks[stamp] = xy
            self._cv.notify_all()


class RosLink(RobotLink):
    """The topic interface: every pose a ``PoseStamped`` on ``topics.pose``, goals ``PoseStamped``
    on ``topics.goal``."""

    def __init__(self, config: SimConfig = SimConfig(interface="topic"), recorder: BagRecorder | None = None):
        super().__init__(config, recorder)
        from geometry_msgs.msg import PoseStamped

        rospy, t = self._rospy, config.topics
        self.pose_pub = rospy.Publisher(t.pose, PoseStamped, queue_size=10_000)
        self._goals: dict[int, tuple[float, float]] = {}
        self.goal_sub = rospy.Subscriber(t.goal, PoseStamped, self._on_goal, queue_size=None)

    def _ends(self) -> list[Any]:
        return [*super()._ends(), self.pose_pub, self.goal_sub]

    def send_report(self, report: Report, view_stamps: Sequence[int], stamp: int) -> None:
        from alcon.ros.ros1_messages import pose_message

        frame = self.config.map_frame
        for pose, s in [*zip(report.views, view_stamps, strict=True), (report.pose, stamp)]:
            self._publish(self.pose_pub, pose_message(pose, s, frame))
        self._send_detections_and_map(report, stamp)

    def finish(self, pose: Pose, stamp: int) -> None:
        """Nothing more to say on the topics."""

    def receive(self, stamp: int, timeout_s: float | None = None) -> tuple[tuple[float, float], tuple[float, float] | None]:
        timeout_s = self.config.reply_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        with self._cv:
            while stamp not in self._goals or stamp not in self._looks:
                left = deadline - time.monotonic()
                if left <= 0 or self._rospy.is_shutdown():
                    raise AlconError(f"no goal from the planner node on {self.goal_sub.resolved_name} within {timeout_s:g} s")
                self._cv.wait(min(left, 0.1))
            goal = self._goals.pop(stamp)
            self._goals = {s: g for s, g in self._goals.items() if s > stamp}
            return goal, self._take_look(stamp)

    def _on_goal(self, msg: Any) -> None:
        from alcon.ros.messages import read_pose

        if self.recorder is not None:
            self.recorder.write(self.goal_sub.resolved_name, msg)
        try:
            stamp, (x, y, _) = read_pose(msg, "goal")
        except AlconError as err:
            self._rospy.logwarn(f"{self.goal_sub.resolved_name}: {err}; ignored")
            return
        with self._cv:
            self._goals[stamp] = (x, y)
            self._cv.notify_all()


def open_link(config: SimConfig, recorder: BagRecorder | None = None) -> RobotLink:
    """The link of ``config.interface``."""
    if config.interface == "topic":
        return RosLink(config, recorder)
    from alcon.ros.action_link import ActionLink

    return ActionLink(config, recorder)


def sim_config_from_params(get: Any, interface: str | None = None) -> SimConfig:
    """:class:`SimConfig` from private parameters (``get(name, default)``, e.g. ``rospy.get_param``);
    ``interface``, when given, instead of ``~interface``."""
    d = SimConfig()
    topics = Topics(**{f.name: str(get(f"~{f.name}_topic", getattr(d.topics, f.name))) for f in fields(Topics)})
    display = DisplayTopics(**{f.name: str(get(f"~{f.name}_topic", getattr(d.display, f.name))) for f in fields(DisplayTopics)})
    values: dict[str, Any] = {}
    for name in ("planner_node", "interface", "map_frame", "base_frame", "move_base_action"):
        values[name] = str(get(f"~{name}", getattr(d, name)))
    if interface is not None:
        values["interface"] = interface
    for name in ("connect_timeout_s", "reply_timeout_s"):
        raw = get(f"~{name}", getattr(d, name))
        try:
            values[name] = float(raw)
        except (TypeError, ValueError):
            raise AlconError(f"ros-sim: {name} must be a number > 0 (s), got {raw!r}") from None
    return SimConfig(topics, display, **values)
