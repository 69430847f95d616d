"""One benchmark episode's robot side, played against a planner node over ROS (``alcon ros-sim``).

:class:`EpisodeRobot` is the episode with the benchmark's meaning of the options: episode ``I`` of
``RunConfig((workspace,), seed)`` (:func:`~alcon.eval.runner.episode_spec`), the simulator's stream
``[seed, I, 1]``, and the protocol's own robot side (:meth:`~alcon.planners.episode.RobotSide.execute_waypoint`,
as :func:`~alcon.planners.waypoint.play_episode` has it: driving on its own map, bumps, views every
0.25 m, facing the look-at point or the unknown side on arrival, the "reached twice" scan, the
budget). What it sends is what a robot stack has (SPEC §14): the prior
map and the task, then at each decision every view pose since the last, the pose, the detections
so far and the internal map. :func:`play` runs the loop over any :class:`Link`; :class:`RosLink` is
the ROS one. The planner node gets the benchmark's planner stream ``[seed, I, 2]`` and phase 1
through its parameters, so the row is the benchmark's row (bar ``decision_ms_median``, here the
round trip from sending the map to receiving the goal).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from alcon.errors import AlconError
from alcon.eval.rows import EpisodeRow
from alcon.eval.runner import RunConfig, episode_row, episode_simulation, episode_spec
from alcon.planners.episode import RobotSide
from alcon.planners.waypoint import Candidate, ObjectDetection, Pose
from alcon.ros.core import TaskOptions, Topics, task_stamp
from alcon.world.map_io import RosMap, grid_to_rosmap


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
        return TaskOptions(planner, (s.seed, s.episode, 2), self.config.episode.rf_decisions, self.config.episode.k_max_m)

    def begin(self) -> None:
        """The start scan."""
        self.side.start()

    @property
    def done(self) -> bool:
        return self.side.done

    def report(self) -> Report:
        sim = self.sim
        views = tuple(sim.view_poses[self._fed:])
        self._fed = len(sim.view_poses)
        xy = sim.world_xy
        detections = tuple(ObjectDetection(d.label, d.center_xy, d.size_xy, kind=d.kind, id=d.source_id)  # type: ignore[arg-type]
                           for d in sim.detector.all)
        return Report(views, (float(xy[0]), float(xy[1]), float(sim.yaw_rad)), detections, grid_to_rosmap(sim.internal.grid))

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


@dataclass(frozen=True)
class SimConfig:
    """``alcon ros-sim``'s settings (private parameters ``~map_topic`` ... of its node)."""

    topics: Topics = Topics()
    planner_node: str = "alcon"
    """The planner node's name, whose private parameters take the task's labels, K and planner."""
    frame_id: str = "map"
    """The frame of everything sent."""
    connect_timeout_s: float = 30.0
    """How long to wait for the planner node's topics."""
    reply_timeout_s: float = 60.0
    """How long to wait for a goal."""


class RosLink:
    """The robot's side of the topics (rospy; the node must be initialised)."""

    def __init__(self, config: SimConfig = SimConfig()):
        import rospy
        from geometry_msgs.msg import PointStamped, PoseArray, PoseStamped
        from nav_msgs.msg import OccupancyGrid
        from rospy.numpy_msg import numpy_msg
        from visualization_msgs.msg import MarkerArray

        self.config = config
        self._rospy = rospy
        self._grid = numpy_msg(OccupancyGrid)
        t = config.topics
        self.prior_pub = rospy.Publisher(t.map, self._grid, queue_size=2, latch=True)
        self.task_pub = rospy.Publisher(t.candidates, PoseArray, queue_size=2, latch=True)
        self.internal_pub = rospy.Publisher(t.internal_map, self._grid, queue_size=10, latch=True)
        self.pose_pub = rospy.Publisher(t.pose, PoseStamped, queue_size=10_000)
        self.detections_pub = rospy.Publisher(t.detections, MarkerArray, queue_size=100)
        self._cv = threading.Condition()
        self._goals: dict[int, tuple[float, float]] = {}
        self._looks: dict[int, tuple[float, float] | None] = {}
        self._subs = [rospy.Subscriber(t.goal, PoseStamped, self._on_goal, queue_size=None),
                      rospy.Subscriber(t.look_at, PointStamped, self._on_look, queue_size=None)]
        self.node = rospy.resolve_name(config.planner_node)
        """The planner node's resolved name."""

    def connect(self) -> None:
        """Wait until the planner node is connected to every topic."""
        rospy = self._rospy
        ends: list[Any] = [self.internal_pub, self.pose_pub, self.detections_pub, self.task_pub, *self._subs]
        deadline = time.monotonic() + self.config.connect_timeout_s
        while any(e.get_num_connections() < 1 for e in ends):
            if rospy.is_shutdown():
                raise AlconError("interrupted while waiting for the planner node")
            if time.monotonic() > deadline:
                names = ", ".join(e.resolved_name for e in ends if e.get_num_connections() < 1)
                raise AlconError(f"no planner node on {names} within {self.config.connect_timeout_s:g} s (is `alcon ros` running?)")
            time.sleep(0.02)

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
            "planner": options.planner, "warmup_decisions": options.warmup_decisions, "k_max_m": options.k_max_m,
        }
        if options.seed is not None:
            params["seed"] = options.seed if isinstance(options.seed, int) else list(options.seed)
        elif rospy.has_param(f"{node}/seed"):
            rospy.delete_param(f"{node}/seed")
        for name, value in params.items():
            rospy.set_param(f"{node}/{name}", value)
        frame = self.config.frame_id
        self.prior_pub.publish(map_message(prior, stamp, frame, self._grid))
        self.task_pub.publish(candidates_message(candidates, stamp, frame))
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

    def send_report(self, report: Report, view_stamps: Sequence[int], stamp: int) -> None:
        from alcon.ros.ros1_messages import detection_markers, map_message, pose_message

        frame = self.config.frame_id
        for pose, s in zip(report.views, view_stamps, strict=True):
            self.pose_pub.publish(pose_message(pose, s, frame))
        self.pose_pub.publish(pose_message(report.pose, stamp, frame))
        self.detections_pub.publish(detection_markers(report.detections, stamp, frame))
        self.internal_pub.publish(map_message(report.internal, stamp, frame, self._grid))

    def receive(self, stamp: int, timeout_s: float | None = None) -> tuple[tuple[float, float], tuple[float, float] | None]:
        """The goal planned on the map stamped ``stamp`` and its look-at point; waits up to
        ``timeout_s`` (default ``reply_timeout_s``)."""
        timeout_s = self.config.reply_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        with self._cv:
            while stamp not in self._goals or stamp not in self._looks:
                left = deadline - time.monotonic()
                if left <= 0 or self._rospy.is_shutdown():
                    raise AlconError(f"no goal from the planner node on {self._subs[0].resolved_name} within {timeout_s:g} s")
                self._cv.wait(min(left, 0.1))
            goal, look = self._goals.pop(stamp), self._looks.pop(stamp)
            self._goals = {s: g for s, g in self._goals.items() if s > stamp}
            self._looks = {s: g for s, g in self._looks.items() if s > stamp}
            return goal, look

    def _on_goal(self, msg: Any) -> None:
        from alcon.ros.messages import read_pose

        try:
            stamp, (x, y, _) = read_pose(msg, "goal")
        except AlconError as err:
            self._rospy.logwarn(f"{self._subs[0].resolved_name}: {err}; ignored")
            return
        with self._cv:
            self._goals[stamp] = (x, y)
            self._cv.notify_all()

    def _on_look(self, msg: Any) -> None:
        from alcon.ros.messages import read_look_at

        try:
            stamp, xy = read_look_at(msg)
        except AlconError as err:
            self._rospy.logwarn(f"{self._subs[1].resolved_name}: {err}; ignored")
            return
        with self._cv:
            self._looks[stamp] = xy
            self._cv.notify_all()


def sim_config_from_params(get: Any) -> SimConfig:
    """:class:`SimConfig` from private parameters (``get(name, default)``, e.g. ``rospy.get_param``)."""
    d = SimConfig()
    topics = Topics(**{f: str(get(f"~{f}_topic", getattr(d.topics, f))) for f in Topics.__dataclass_fields__})
    try:
        return SimConfig(topics, str(get("~planner_node", d.planner_node)), str(get("~frame_id", d.frame_id)),
                         float(get("~connect_timeout_s", d.connect_timeout_s)), float(get("~reply_timeout_s", d.reply_timeout_s)))
    except (TypeError, ValueError) as err:
        raise AlconError(f"bad ros-sim parameter: {err}") from None
