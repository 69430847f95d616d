"""A robot that sends the planner node one case of bad input between good ones (run by test_node.py).

``python probe.py CASE`` (with the ROS environment of a running master and ``alcon ros`` in the
same namespace) plays CASE, checks that every goal it gets lies on a free cell of the map it was
planned on, and prints ``PROBE OK`` and the goals' stamps as JSON; any failure exits non-zero.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import rospy
from geometry_msgs.msg import PoseStamped
from visualization_msgs.msg import Marker, MarkerArray

from alcon.errors import AlconError
from alcon.planners.waypoint import Candidate, ObjectDetection
from alcon.ros.core import TaskOptions
from alcon.ros.node import init_ros
from alcon.ros.robot import Report, RosLink, SimConfig, Stamps
from alcon.ros.ros1_messages import detection_markers, make_header, map_message, quaternion_of_yaw
from alcon.world.grid import FREE
from alcon.world.map_io import RosMap, rosmap_to_grid

RES = 0.1


def room(width: int, height: int, free: tuple[int, int, int, int] | None = None) -> RosMap:
    """``width`` x ``height`` cells of 0.1 m: walls around, free inside; or, with ``free`` (rows
    r0..r1, cols c0..c1), free there and unknown elsewhere (an internal map)."""
    data = np.full((height, width), -1 if free else 0, dtype=np.int8)
    if free:
        r0, r1, c0, c1 = free
        data[r0:r1, c0:c1] = 0
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    return RosMap(data, RES, (0.0, 0.0, 0.0))


PRIOR = room(100, 60)
INTERNAL = room(60, 40, (5, 35, 5, 30))
POSE = (1.5, 2.0, 0.0)
SOFA = ObjectDetection("sofa", (2.0, 3.0), (0.8, 0.4), id=7)
TASK = [Candidate(4.5, 2.0, "television", 1.0)]


class Probe:
    def __init__(self) -> None:
        init_ros("probe", [], anonymous=True)
        self.link = RosLink(SimConfig())
        self.stamps = Stamps()
        self.goals: dict[int, tuple[float, float]] = {}
        self.maps: dict[int, RosMap] = {}

    def connect(self, task: bool = True) -> None:
        self.link.connect()
        if task:
            self.task()

    def task(self) -> None:
        self.link.send_task(PRIOR, TASK, TaskOptions("nf"), self.stamps.next())

    def report(self, internal: RosMap = INTERNAL, pose: tuple[float, float, float] = POSE,
               detections: tuple[ObjectDetection, ...] = (SOFA,)) -> int:
        stamp = self.stamps.next()
        self.maps[stamp] = internal
        self.link.send_report(Report((), pose, detections, internal), [], stamp)
        return stamp

    def expect_goal(self, stamp: int, timeout_s: float = 20.0) -> None:
        goal, _ = self.link.receive(stamp, timeout_s)
        m = self.maps[stamp]
        cells = rosmap_to_grid(m)
        cell = cells.frame.world_to_cell(goal)
        r, c = int(cell[0]), int(cell[1])
        if not (0 <= r < m.height and 0 <= c < m.width) or cells.cells[r, c] != FREE:
            raise AssertionError(f"goal {goal} for the map stamped {stamp} is not on a free cell of it")
        self.goals[stamp] = goal

    def expect_no_goal(self, stamp: int, wait_s: float = 1.5) -> None:
        try:
            goal, _ = self.link.receive(stamp, wait_s)
        except AlconError:
            return
        raise AssertionError(f"a goal {goal} came for a map the node should have ignored")

    def publish_map(self, internal: RosMap, mangle: str) -> int:
        """The pose, the detections and an internal map broken as ``mangle`` says, stamped alike."""
        stamp = self.stamps.next()
        msg = map_message(internal, stamp, "map")
        if mangle == "length":
            msg.data = msg.data[:-1]
        elif mangle == "resolution":
            msg.info.resolution = 0.0
        self.link.pose_pub.publish(PoseStamped(make_header(stamp, "map"), _pose_msg(POSE)))
        self.link.detections_pub.publish(detection_markers([SOFA], stamp, "map"))
        self.link.internal_pub.publish(msg)
        return stamp


def _pose_msg(pose: tuple[float, float, float]):  # -> geometry_msgs/Pose
    from geometry_msgs.msg import Point, Pose

    return Pose(Point(pose[0], pose[1], 0.0), quaternion_of_yaw(pose[2]))


def main(case: str) -> None:
    p = Probe()
    if case == "task_before_map":
        p.link.connect()
        rospy.set_param(f"{p.link.node}/candidate_labels", [c.label for c in TASK])
        rospy.set_param(f"{p.link.node}/candidate_k_m", [c.k_m for c in TASK])
        rospy.set_param(f"{p.link.node}/planner", "nf")
        from alcon.ros.ros1_messages import candidates_message

        p.link.task_pub.publish(candidates_message(TASK, p.stamps.next(), "map"))
        time.sleep(1.0)
        p.link.prior_pub.publish(map_message(PRIOR, p.stamps.next(), "map", p.link.prior_pub.data_class))
        p.expect_goal(p.report())
    elif case == "good":
        p.connect()
        p.expect_goal(p.report())
    elif case in ("length", "resolution"):
        p.connect()
        p.expect_goal(p.report())
        p.expect_no_goal(p.publish_map(INTERNAL, case))
        p.expect_goal(p.report())
    elif case == "nan_pose":
        p.connect()
        p.expect_goal(p.report())
        bad = PoseStamped(make_header(p.stamps.next(), "map"), _pose_msg(POSE))
        bad.pose.position.x = math.nan
        p.link.pose_pub.publish(bad)
        p.expect_goal(p.report())
    elif case == "unlabelled":
        p.connect()
        stamp = p.stamps.next()
        markers = detection_markers([SOFA], stamp, "map")
        markers.markers.append(Marker(header=make_header(stamp, "map"), ns="", id=8, type=Marker.CUBE, action=Marker.ADD))
        p.maps[stamp] = INTERNAL
        p.link.pose_pub.publish(PoseStamped(make_header(stamp, "map"), _pose_msg(POSE)))
        p.link.detections_pub.publish(MarkerArray(markers.markers))
        p.link.internal_pub.publish(map_message(INTERNAL, stamp, "map", p.link.internal_pub.data_class))
        p.expect_goal(stamp)
    elif case == "size_change":
        p.connect()
        p.expect_goal(p.report())
        bigger = room(80, 50, (5, 45, 5, 50))
        p.expect_goal(p.report(bigger, (4.0, 3.0, 1.0)))
        p.expect_goal(p.report(bigger, (4.2, 3.0, 1.0)))
    else:
        raise SystemExit(f"unknown case {case}")
    print("PROBE OK " + json.dumps({str(k): v for k, v in p.goals.items()}), flush=True)
    rospy.signal_shutdown("done")


if __name__ == "__main__":
    main(sys.argv[1])
