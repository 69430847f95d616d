"""The planner node, ``alcon ros`` (rospy): a thin layer over :mod:`alcon.ros.core`.

Subscriptions convert each message (:mod:`alcon.ros.messages`) into the :class:`~alcon.ros.core.Inbox`;
one worker thread takes the jobs, runs them on the :class:`~alcon.ros.core.PlannerCore` and
publishes (:mod:`alcon.ros.ros1_messages`) the look-at point, the goal and the status, in that
order. With :class:`~alcon.ros.robot.RosLink` and the commands, this is the only code that imports
``rospy``. Bad input logs one line naming the topic and the problem, and the message is dropped;
the node keeps running.

**Parameters** (private; the node's name is ``alcon``, so ``~planner`` is ``/alcon/planner``):

* topics ``~map_topic``, ``~internal_map_topic``, ``~pose_topic``, ``~detections_topic``,
  ``~candidates_topic``, ``~goal_topic``, ``~status_topic``, ``~look_at_topic`` (:class:`~alcon.ros.core.Topics`);
* timing ``~sync_timeout_s``, ``~replan_period_s``, ``~goal_tolerance_m`` (:class:`~alcon.ros.core.SyncConfig`);
  ``~frame_id`` (of goals when the internal map has none), ``~master_check_s``;
* read at every task (when a ``PoseArray`` arrives): ``~candidate_labels`` (list of str, one per
  pose), ``~candidate_k_m`` (K in m: one number, or a list with one per pose), ``~planner``,
  ``~seed`` (int or list of ints; unset: fresh entropy), ``~warmup_decisions``, ``~k_max_m``
  (:class:`~alcon.ros.core.TaskOptions`). The node writes the values it starts with back, so
  ``rosparam get /alcon/planner`` tells.

**The master going away.** Connections between nodes outlive the master; the node watches it
(every ``~master_check_s``), logs one line when it is lost and one when it is back, and then
registers its topics and parameters again with the new master (the ROS master and slave XML-RPC
calls), so nodes started after the restart find it.
"""

from __future__ import annotations

import threading
import time
import xmlrpc.client
from dataclasses import dataclass, fields
from typing import Any

from alcon.errors import AlconError
from alcon.ros.core import Inbox, Job, Output, PlannerCore, StartJob, SyncConfig, Task, TaskOptions, Topics, task_options, task_stamp
from alcon.ros.messages import read_candidates, read_map, read_markers, read_pose, stamp_ns
from alcon.ros.ros1_messages import goal_message, look_at_message

NODE_NAME: str = "alcon"


@dataclass(frozen=True)
class NodeConfig:
    """The node's settings."""

    topics: Topics = Topics()
    options: TaskOptions = TaskOptions()
    """The planner options a task takes unless its parameters say otherwise."""
    sync: SyncConfig = SyncConfig()
    frame_id: str = "map"
    """The goals' frame when the internal map names none."""
    master_check_s: float = 1.0
    """How often the node checks that the master is there."""


def node_config_from_params(get: Any) -> NodeConfig:
    """:class:`NodeConfig` from private parameters (``get(name, default)``, e.g. ``rospy.get_param``)."""
    d = NodeConfig()
    topics = Topics(**{f.name: str(get(f"~{f.name}_topic", getattr(d.topics, f.name))) for f in fields(Topics)})
    options = task_options(get("~planner", d.options.planner), get("~seed", d.options.seed),
                           get("~warmup_decisions", d.options.warmup_decisions), get("~k_max_m", d.options.k_max_m))
    values = {}
    for name, default in (("sync_timeout_s", d.sync.sync_timeout_s), ("replan_period_s", d.sync.replan_period_s),
                          ("goal_tolerance_m", d.sync.goal_tolerance_m), ("master_check_s", d.master_check_s)):
        raw = get(f"~{name}", default)
        try:
            value = float(raw)
        except (TypeError, ValueError):
            raise AlconError(f"parameter ~{name} must be a number, got {raw!r}") from None
        if not value >= 0 or value == float("inf"):
            raise AlconError(f"parameter ~{name} must be a finite number >= 0, got {raw!r}")
        values[name] = value
    if values["master_check_s"] <= 0:
        raise AlconError("parameter ~master_check_s must be > 0")
    sync = SyncConfig(values["sync_timeout_s"], values["replan_period_s"], values["goal_tolerance_m"])
    return NodeConfig(topics, options, sync, str(get("~frame_id", d.frame_id)), values["master_check_s"])


class PlannerNode:
    """The rospy node (``rospy.init_node`` must have been called)."""

    def __init__(self, config: NodeConfig = NodeConfig()):
        import rospy
        from geometry_msgs.msg import PointStamped, PoseArray, PoseStamped
        from nav_msgs.msg import OccupancyGrid
        from rospy.numpy_msg import numpy_msg
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray

        self._rospy = rospy
        self.config = config
        t = Topics(**{f.name: rospy.resolve_name(getattr(config.topics, f.name)) for f in fields(Topics)})
        self.topics = t
        self.inbox = Inbox(config.sync, t, self._log)
        self.core = PlannerCore(t, self._log)
        grid = numpy_msg(OccupancyGrid)
        self._goal = rospy.Publisher(t.goal, PoseStamped, queue_size=10)
        self._look = rospy.Publisher(t.look_at, PointStamped, queue_size=10)
        self._status = rospy.Publisher(t.status, String, queue_size=10)
        self._string = String
        self._subs = [
            rospy.Subscriber(t.map, grid, self._on_prior, queue_size=None),
            rospy.Subscriber(t.internal_map, grid, self._on_map, queue_size=None),
            rospy.Subscriber(t.pose, PoseStamped, self._on_pose, queue_size=None),
            rospy.Subscriber(t.detections, MarkerArray, self._on_markers, queue_size=None),
            rospy.Subscriber(t.candidates, PoseArray, self._on_task, queue_size=None),
        ]
        self._params = self._effective_params()
        self._put_params()

    # ------------------------------------------------------------------ logging, parameters

    def _log(self, level: str, line: str) -> None:
        rospy = self._rospy
        {"info": rospy.loginfo, "warn": rospy.logwarn, "debug": rospy.logdebug}.get(level, rospy.logwarn)(line)

    def _effective_params(self) -> dict[str, Any]:
        c = self.config
        params: dict[str, Any] = {f"{f.name}_topic": getattr(c.topics, f.name) for f in fields(Topics)}
        params.update(planner=c.options.planner, warmup_decisions=c.options.warmup_decisions, k_max_m=c.options.k_max_m,
                      sync_timeout_s=c.sync.sync_timeout_s, replan_period_s=c.sync.replan_period_s,
                      goal_tolerance_m=c.sync.goal_tolerance_m, frame_id=c.frame_id, master_check_s=c.master_check_s)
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
                                   rospy.get_param("~warmup_decisions", o.warmup_decisions), rospy.get_param("~k_max_m", o.k_max_m))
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

    def _publish(self, out: Output) -> None:
        try:
            if out.goal is not None:
                g = out.goal
                self._look.publish(look_at_message(g.look_at_xy, g.stamp, g.frame_id))
                self._goal.publish(goal_message(g.xy, g.yaw_rad, g.stamp, g.frame_id))
            self._status.publish(self._string(out.status))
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
        pubs = [(p.resolved_name, p.type) for p in (self._goal, self._look, self._status)]
        pubs.append((rospy.resolve_name("/rosout"), "rosgraph_msgs/Log"))
        for topic, type_ in pubs:
            master.registerPublisher(topic, type_, api)
        node = xmlrpc.client.ServerProxy(api)
        for s in self._subs:
            publishers = master.registerSubscriber(s.resolved_name, s.type, api)
            node.publisherUpdate("/master", s.resolved_name, publishers)
        for name, value in self._params.items():
            if not rospy.has_param(f"~{name}"):
                rospy.set_param(f"~{name}", value)
        return len(pubs) + len(self._subs)

    def spin(self) -> None:
        """Run until ROS shuts the node down (Ctrl-C)."""
        rospy = self._rospy
        threading.Thread(target=self._work, name="alcon-planner", daemon=True).start()
        threading.Thread(target=self._watch_master, name="alcon-master-watch", daemon=True).start()
        t = self.topics
        self._log("info", f"alcon ros: planner {self.config.options.planner}; in {t.map}, {t.internal_map}, {t.pose}, "
                          f"{t.detections}, {t.candidates}; out {t.goal}, {t.look_at}, {t.status}")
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
