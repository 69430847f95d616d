"""The planner node, ``alcon ros`` (rospy): a thin layer over :mod:`alcon.ros.core`.

Subscriptions convert each message (:mod:`alcon.ros.messages`) into the :class:`~alcon.ros.core.Inbox`;
one worker thread takes the jobs, runs them on the :class:`~alcon.ros.core.PlannerCore` and
publishes (:mod:`alcon.ros.ros1_messages`) the look-at point, the goal and the status, in that
order, then what the planner thinks (:mod:`alcon.ros.rviz`) on each display topic a subscriber
listens to. Only it, its pose and goal links (:mod:`alcon.ros.tf_pose`, :mod:`alcon.ros.move_base`),
the robot side and the commands import ``rospy``. Bad input logs one line naming the topic and the
problem, and the message is dropped; the node keeps running. It speaks as the navigation stack
does (explore_lite):

* **the pose** from tf (``~pose_source`` ``tf``, :mod:`alcon.ros.tf_pose`): ``~map_frame ->
  ~base_frame`` at the stamp of every transform on that chain (the views), from ``/tf`` and
  ``/tf_static`` (remap them as usual, e.g. ``/tf:=/robot1/tf``); or ``PoseStamped`` on
  ``~pose_topic`` (``topic``);
* **the goal** as the ``move_base`` action (``~goal_interface`` ``action``, :mod:`alcon.ros.move_base`):
  a goal that ends without success, or makes no progress for ``~progress_timeout_s``, replans at
  once; an aborted or stalled goal is given up on first (blacklisted); a goal that succeeded waits
  for the robot's next internal map, as a goal reached does; or ``PoseStamped`` on ``~goal_topic``
  (``topic``, RViz's goal tool's);
* **RViz**: the frontier clusters, the PVP candidates with their K circles, the score map and the
  belief (0..100) and the path (:class:`~alcon.ros.core.DisplayTopics`), computed only while
  subscribed; ``alcon.rviz`` beside the launch file (``alcon ros --launch-file``) shows them.

**Parameters** (private; the node's name is ``alcon``, so ``~planner`` is ``/alcon/planner``):

* topics ``~map_topic``, ``~internal_map_topic``, ``~pose_topic``, ``~detections_topic``,
  ``~candidates_topic``, ``~goal_topic``, ``~status_topic``, ``~look_at_topic`` (:class:`~alcon.ros.core.Topics`);
  display topics ``~frontiers_topic``, ``~candidates_viz_topic``, ``~score_map_topic``,
  ``~belief_topic``, ``~path_topic`` (:class:`~alcon.ros.core.DisplayTopics`);
* the robot stack (:class:`NodeConfig`): ``~pose_source`` (``tf`` | ``topic``), ``~map_frame``,
  ``~base_frame``, ``~goal_interface`` (``action`` | ``topic``), ``~move_base_action``,
  ``~progress_timeout_s``;
* timing ``~sync_timeout_s``, ``~replan_period_s``, ``~goal_tolerance_m`` (:class:`~alcon.ros.core.SyncConfig`);
  ``~frame_id`` (of goals when the internal map has none), ``~master_check_s``;
* read at every task (when a ``PoseArray`` arrives): ``~candidate_labels`` (list of str, one per
  pose), ``~candidate_k_m`` (K in m: one number, or a list with one per pose),
  ``~candidate_k_error`` (``uniform`` | ``gaussian``: what K means), ``~candidate_anchored`` (bool:
  the prior is exact where the robot starts, a SLAM's own map), ``~planner``,
  ``~seed`` (int or list of ints; unset: fresh entropy), ``~warmup_decisions``, ``~k_max_m``
  (:class:`~alcon.ros.core.TaskOptions`). The node writes the values it starts with back, so
  ``rosparam get /alcon/planner`` tells.

**The master going away.** Connections between nodes outlive the master; the node watches it
(every ``~master_check_s``), logs one line when it is lost and one when it is back, and then
registers its topics and parameters again with the new master (the ROS master and slave XML-RPC
calls), so nodes started after the restart find it.
"""

from __future__ import annotations

import math
import re
import threading
import time
import xmlrpc.client
from dataclasses import dataclass, fields, replace
from typing import Any, Literal

from alcon.errors import AlconError
from alcon.ros.core import (
    DisplayTopics,
    Inbox,
    Job,
    Output,
    PlannerCore,
    ProgressWatch,
    StartJob,
    StepJob,
    SyncConfig,
    Task,
    TaskOptions,
    Topics,
    task_options,
    task_stamp,
)
from alcon.ros.messages import read_candidates, read_map, read_markers, read_pose, stamp_ns
from alcon.ros.ros1_messages import look_at_message, map_message

NODE_NAME: str = "alcon"
POSE_SOURCES: tuple[str, ...] = ("tf", "topic")
"""The values of :attr:`NodeConfig.pose_source`."""
GOAL_INTERFACES: tuple[str, ...] = ("action", "topic")
"""The values of :attr:`NodeConfig.goal_interface`."""

_FRAME = re.compile(r"/?[A-Za-z0-9_][A-Za-z0-9_./-]*")
_NAME = re.compile(r"[~/]?[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*")


@dataclass(frozen=True)
class NodeConfig:
    """The node's settings."""

    topics: Topics = Topics()
    """The topics in and out (``~map_topic`` ...)."""
    display: DisplayTopics = DisplayTopics()
    """The RViz outputs' topics (``~frontiers_topic`` ...)."""
    options: TaskOptions = TaskOptions()
    """The planner options a task takes unless its parameters say otherwise."""
    sync: SyncConfig = SyncConfig()
    """When the node steps."""
    frame_id: str = "map"
    """The goals' frame when the internal map names none."""
    master_check_s: float = 1.0
    """How often the node checks that the master is there."""
    pose_source: Literal["tf", "topic"] = "tf"
    """Where the robot's poses come from: ``tf`` (``map_frame -> base_frame``, a robot stack's) or
    ``topic`` (``geometry_msgs/PoseStamped`` on ``topics.pose``)."""
    goal_interface: Literal["action", "topic"] = "action"
    """How goals go out: ``action`` (``move_base_action``, as explore_lite drives move_base) or
    ``topic`` (``geometry_msgs/PoseStamped`` on ``topics.goal``, RViz's goal tool's)."""
    map_frame: str = "map"
    """tf's frame of the maps: the poses are the base's in it."""
    base_frame: str = "base_link"
    """tf's frame of the robot."""
    move_base_action: str = "move_base"
    """The ``move_base_msgs/MoveBaseAction`` server (relative: in the node's namespace)."""
    progress_timeout_s: float = 30.0
    """A goal whose base reports no progress toward it for this long is cancelled and given up on
    (explore_lite's ``progress_timeout``); 0: never. The action only."""


def _number(get: Any, name: str, default: float) -> float:
    raw = get(f"~{name}", default)
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise AlconError(f"parameter ~{name} must be a number, got {raw!r}") from None
    if not value >= 0 or value == math.inf:
        raise AlconError(f"parameter ~{name} must be a finite number >= 0, got {raw!r}")
    return value


def _choice(get: Any, name: str, default: str, values: tuple[str, ...]) -> Any:
    raw = get(f"~{name}", default)
    if raw not in values:
        raise AlconError(f"parameter ~{name} must be one of {', '.join(values)}, got {raw!r}")
    return raw


def _match(get: Any, name: str, default: str, pattern: re.Pattern[str], what: str) -> str:
    raw = get(f"~{name}", default)
    if not isinstance(raw, str) or not pattern.fullmatch(raw):
        raise AlconError(f"parameter ~{name} must be {what}, got {raw!r}")
    return raw


def node_config_from_params(get: Any) -> NodeConfig:
    """:class:`NodeConfig` from private parameters (``get(name, default)``, e.g. ``rospy.get_param``)."""
    d = NodeConfig()
    topics = Topics(**{f.name: str(get(f"~{f.name}_topic", getattr(d.topics, f.name))) for f in fields(Topics)})
    display = DisplayTopics(**{f.name: str(get(f"~{f.name}_topic", getattr(d.display, f.name))) for f in fields(DisplayTopics)})
    options = task_options(get("~planner", d.options.planner), get("~seed", d.options.seed),
                           get("~warmup_decisions", d.options.warmup_decisions), get("~k_max_m", d.options.k_max_m),
                           get("~candidate_k_error", d.options.k_error), get("~candidate_anchored", d.options.anchored))
    sync = SyncConfig(_number(get, "sync_timeout_s", d.sync.sync_timeout_s), _number(get, "replan_period_s", d.sync.replan_period_s),
                      _number(get, "goal_tolerance_m", d.sync.goal_tolerance_m))
    master_check_s = _number(get, "master_check_s", d.master_check_s)
    if master_check_s <= 0:
        raise AlconError("parameter ~master_check_s must be > 0")
    frame = "a tf frame name (letters, digits, _ . / -)"
    map_frame = _match(get, "map_frame", d.map_frame, _FRAME, frame)
    base_frame = _match(get, "base_frame", d.base_frame, _FRAME, frame)
    if map_frame.lstrip("/") == base_frame.lstrip("/"):
        raise AlconError(f"parameters ~map_frame and ~base_frame must differ, both are {map_frame!r}")
    return NodeConfig(topics, display, options, sync, str(get("~frame_id", d.frame_id)), master_check_s,
                      _choice(get, "pose_source", d.pose_source, POSE_SOURCES),
                      _choice(get, "goal_interface", d.goal_interface, GOAL_INTERFACES), map_frame, base_frame,
                      _match(get, "move_base_action", d.move_base_action, _NAME, "a ROS name"),
                      _number(get, "progress_timeout_s", d.progress_timeout_s))


class PlannerNode:
    """The rospy node (``rospy.init_node`` must have been called)."""

    def __init__(self, config: NodeConfig = NodeConfig()):
        import rospy
        from geometry_msgs.msg import PointStamped, PoseArray, PoseStamped
        from nav_msgs.msg import OccupancyGrid, Path
        from rospy.numpy_msg import numpy_msg
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray

        from alcon.ros.move_base import ActionGoals, TopicGoals

        self._rospy = rospy
        self.config = config
        t = Topics(**{f.name: rospy.resolve_name(getattr(config.topics, f.name)) for f in fields(Topics)})
        self.topics = t
        said = replace(t, pose=f"tf {config.map_frame} -> {config.base_frame}") if config.pose_source == "tf" else t
        self.inbox = Inbox(config.sync, said, self._log)
        self.core = PlannerCore(said, self._log)
        grid = numpy_msg(OccupancyGrid)
        self._grid = grid
        self._look = rospy.Publisher(t.look_at, PointStamped, queue_size=10)
        self._status = rospy.Publisher(t.status, String, queue_size=10)
        self._string = String
        self._subs = [
            rospy.Subscriber(t.map, grid, self._on_prior, queue_size=None),
            rospy.Subscriber(t.internal_map, grid, self._on_map, queue_size=None),
            rospy.Subscriber(t.detections, MarkerArray, self._on_markers, queue_size=None),
            rospy.Subscriber(t.candidates, PoseArray, self._on_task, queue_size=None),
        ]
        if config.pose_source == "tf":
            from tf2_msgs.msg import TFMessage

            from alcon.ros.tf_pose import TfPoses

            self._tf = TfPoses(config.map_frame, config.base_frame, self.inbox.put_pose, self._log)
            self._subs += [rospy.Subscriber("/tf", TFMessage, self._tf.on_tf, queue_size=None),
                           rospy.Subscriber("/tf_static", TFMessage, self._tf.on_tf_static, queue_size=None)]
        else:
            self._subs.append(rospy.Subscriber(t.pose, PoseStamped, self._on_pose, queue_size=None))
        self._goals: ActionGoals | TopicGoals
        if config.goal_interface == "action":
            watch = ProgressWatch(config.progress_timeout_s, config.sync.goal_tolerance_m)
            self._goals = ActionGoals(config.move_base_action, self.inbox, watch, self._log)
        else:
            self._goals = TopicGoals(t.goal)
        types = {"frontiers": MarkerArray, "candidates_viz": MarkerArray, "score_map": grid, "belief": grid, "path": Path}
        self._display = {f.name: rospy.Publisher(getattr(config.display, f.name), types[f.name], queue_size=2)
                         for f in fields(DisplayTopics)}
        self._params = self._effective_params()
        self._put_params()

    # ------------------------------------------------------------------ logging, parameters

    def _log(self, level: str, line: str) -> None:
        rospy = self._rospy
        {"info": rospy.loginfo, "warn": rospy.logwarn, "debug": rospy.logdebug}.get(level, rospy.logwarn)(line)

    def _effective_params(self) -> dict[str, Any]:
        c = self.config
        params: dict[str, Any] = {f"{f.name}_topic": getattr(c.topics, f.name) for f in fields(Topics)}
        params.update({f"{f.name}_topic": getattr(c.display, f.name) for f in fields(DisplayTopics)})
        params.update(planner=c.options.planner, warmup_decisions=c.options.warmup_decisions, k_max_m=c.options.k_max_m,
                      candidate_k_error=c.options.k_error, candidate_anchored=c.options.anchored, sync_timeout_s=c.sync.sync_timeout_s,
                      replan_period_s=c.sync.replan_period_s,
                      goal_tolerance_m=c.sync.goal_tolerance_m, frame_id=c.frame_id, master_check_s=c.master_check_s,
                      pose_source=c.pose_source, goal_interface=c.goal_interface, map_frame=c.map_frame, base_frame=c.base_frame,
                      move_base_action=c.move_base_action, progress_timeout_s=c.progress_timeout_s)
        if c.options.seed is not None:
            params["seed"] = c.options.seed if isinstance(c.options.seed, int) else list(c.options.seed)
        return params

    def _put_params(self) -> None:
        for name, value in self._params.items():
            self._rospy.set_param(f"~{name}", value)

    # ------------------------------------------------------------------ callbacks

    def _on_prior(self, msg: Any) -> None:
        try:
            m = read_map(msg, "prior map")
        except AlconError as err:
            self._log("warn", f"{self.topics.map}: {err}; message ignored")
            return
        self.inbox.put_prior(stamp_ns(msg.header), m)

    def _on_map(self, msg: Any) -> None:
        try:
            m = read_map(msg, "internal map")
        except AlconError as err:
            self._log("warn", f"{self.topics.internal_map}: {err}; message ignored")
            return
        self.inbox.put_map(stamp_ns(msg.header), str(msg.header.frame_id) or self.config.frame_id, m)

    def _on_pose(self, msg: Any) -> None:
        try:
            stamp, pose = read_pose(msg)
        except AlconError as err:
            self._log("warn", f"{self.topics.pose}: {err}; message ignored")
            return
        self.inbox.put_pose(stamp, pose)

    def _on_markers(self, msg: Any) -> None:
        updates, problems = read_markers(msg)
        if problems:
            more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
            self._log("warn", f"{self.topics.detections}: {problems[0]}{more}; ignored, the other markers are used")
        self.inbox.put_markers(updates)

    def _on_task(self, msg: Any) -> None:
        rospy, o = self._rospy, self.config.options
        try:
            labels = rospy.get_param("~candidate_labels", None)
            k_m = rospy.get_param("~candidate_k_m", None)
            options = task_options(rospy.get_param("~planner", o.planner), rospy.get_param("~seed", o.seed),
                                   rospy.get_param("~warmup_decisions", o.warmup_decisions), rospy.get_param("~k_max_m", o.k_max_m),
                                   rospy.get_param("~candidate_k_error", o.k_error),
                                   rospy.get_param("~candidate_anchored", o.anchored))
        except AlconError as err:
            self._log("warn", f"{self.topics.candidates}: {err}; task ignored")
            return
        except OSError as err:
            self._log("warn", f"{self.topics.candidates}: cannot read the task's parameters from the master ({err}); task ignored")
            return
        try:
            if labels is None:
                raise AlconError(f"no labels: set {rospy.resolve_name('~candidate_labels')} (a list of strings, one per pose) first")
            if k_m is None:
                raise AlconError(f"no K: set {rospy.resolve_name('~candidate_k_m')} (m; a number, or a list with one per pose) first")
            candidates = read_candidates(msg, labels, k_m)
        except AlconError as err:
            self._log("warn", f"{self.topics.candidates}: {err}; task ignored")
            return
        self.inbox.put_task(Task(stamp_ns(msg.header), tuple(candidates), options))

    # ------------------------------------------------------------------ the worker, the master

    def _work(self) -> None:
        rospy = self._rospy
        while not rospy.is_shutdown():
            self._goals.poll()
            job: Job | None = self.inbox.take()
            if job is None:
                self.inbox.wait(0.05)
                continue
            try:
                out = self.core.run(job)
            except Exception as err:  # a bug, not bad input: say so once per step and go on
                self._log("warn", f"planner failed: {type(err).__name__}: {err}")
                out = None
            self.inbox.done(job, out)
            if out is not None:
                self._publish(out)
            elif isinstance(job, StartJob) and self.core.planner is not None:
                try:
                    rospy.set_param("~task_stamp", task_stamp(job.task.stamp))
                except OSError as err:
                    self._log("warn", f"cannot tell the master which task runs ({err})")
            stamp, frame = (job.stamp, job.frame_id) if isinstance(job, StepJob) else (job.task.stamp, self.config.frame_id)
            self._publish_display(stamp, frame)

    def _publish(self, out: Output) -> None:
        try:
            if out.goal is not None:
                g = out.goal
                self._look.publish(look_at_message(g.look_at_xy, g.stamp, g.frame_id))
                self._goals.send(g)
            self._status.publish(self._string(out.status))
        except self._rospy.ROSException as err:  # shutting down
            self._log("debug", f"not published: {err}")

    def _publish_display(self, stamp: int, frame_id: str) -> None:
        """What the planner thinks, on each display topic someone listens to."""
        wanted = [name for name, pub in self._display.items() if pub.get_num_connections() > 0]
        if not wanted:
            return
        from alcon.ros.rviz import display_markers, path_message

        try:
            view = self.core.view(wanted)
        except Exception as err:  # a bug, not bad input: the planner goes on without its picture
            self._log("warn", f"display failed: {type(err).__name__}: {err}")
            return
        try:
            for name in wanted:
                part = getattr(view, name)
                if part is None:
                    continue
                if name in ("frontiers", "candidates_viz"):
                    msg = display_markers(part, stamp, frame_id)
                elif name == "path":
                    msg = path_message(part, stamp, frame_id)
                else:
                    msg = map_message(part, stamp, frame_id, self._grid)
                self._display[name].publish(msg)
        except self._rospy.ROSException as err:  # shutting down
            self._log("debug", f"not published: {err}")

    def _watch_master(self) -> None:
        import rosgraph

        rospy = self._rospy
        uri = rosgraph.get_master_uri()
        master = rosgraph.Master(rospy.get_name())
        try:
            pid = master.getPid()
        except Exception:
            pid = None
        up = pid is not None
        while not rospy.is_shutdown():
            time.sleep(self.config.master_check_s)
            try:
                now_pid = master.getPid()
            except Exception:
                if up:
                    self._log("warn", f"lost the ROS master at {uri}; the node runs on (connections stay up) and registers "
                                      "again when the master is back")
                    up = False
                continue
            if up and now_pid == pid:
                continue
            try:
                n = self._register(master)
            except Exception as err:
                self._log("debug", f"registering with the master failed ({err}); retrying")
                continue
            self._log("info", f"the ROS master at {uri} is back: registered {n} topics and the parameters again")
            up, pid = True, now_pid

    def _register(self, master: Any) -> int:
        """Register every topic and parameter of the node with a (new) master."""
        rospy = self._rospy
        api = rospy.get_node_uri()
        pubs = [(p.resolved_name, p.type) for p in (self._look, self._status, *self._goals.publishers, *self._display.values())]
        pubs.append((rospy.resolve_name("/rosout"), "rosgraph_msgs/Log"))
        for topic, type_ in pubs:
            master.registerPublisher(topic, type_, api)
        node = xmlrpc.client.ServerProxy(api)
        subs = [*self._subs, *self._goals.subscribers]
        for s in subs:
            publishers = master.registerSubscriber(s.resolved_name, s.type, api)
            node.publisherUpdate("/master", s.resolved_name, publishers)
        for name, value in self._params.items():
            if not rospy.has_param(f"~{name}"):
                rospy.set_param(f"~{name}", value)
        return len(pubs) + len(subs)

    def spin(self) -> None:
        """Run until ROS shuts the node down (Ctrl-C)."""
        rospy = self._rospy
        threading.Thread(target=self._work, name="alcon-planner", daemon=True).start()
        threading.Thread(target=self._watch_master, name="alcon-master-watch", daemon=True).start()
        t, c = self.topics, self.config
        pose = f"tf {c.map_frame} -> {c.base_frame}" if c.pose_source == "tf" else t.pose
        goal = f"the move_base action {rospy.resolve_name(c.move_base_action)}" if c.goal_interface == "action" else t.goal
        self._log("info", f"alcon ros: planner {c.options.planner}; in {t.map}, {t.internal_map}, {pose}, "
                          f"{t.detections}, {t.candidates}; out {goal}, {t.look_at}, {t.status}")
        rospy.spin()


def init_ros(name: str, argv: list[str], anonymous: bool = False) -> None:
    """``rospy.init_node`` with ROS arguments (``_param:=value``, ``__ns:=...``), after checking the master."""
    import rosgraph
    import rospy

    uri = rosgraph.get_master_uri()
    if not rosgraph.is_master_online(uri):
        raise AlconError(f"no ROS master at {uri} (start `roscore`, or set ROS_MASTER_URI)")
    rospy.init_node(name, argv=[name, *argv], anonymous=anonymous)


def run_node(argv: list[str]) -> int:
    """``alcon ros``: run the planner node until it is shut down."""
    import rospy

    init_ros(NODE_NAME, argv)
    node = PlannerNode(node_config_from_params(rospy.get_param))
    node.spin()
    return 0
