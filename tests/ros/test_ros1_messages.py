"""ROS 1's message objects of the plain conversions, through the wire format (no master)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_harness import NO_ROSPY, wire

pytest.importorskip("rospy", reason=NO_ROSPY)
pytest.importorskip("visualization_msgs.msg", reason=NO_ROSPY)

from geometry_msgs.msg import Point, PointStamped, PoseStamped, Quaternion
from nav_msgs.msg import OccupancyGrid
from rospy.numpy_msg import numpy_msg
from visualization_msgs.msg import Marker, MarkerArray

from alcon.errors import AlconError
from alcon.planners.waypoint import Candidate, ObjectDetection
from alcon.ros.messages import (
    MARKER_ADD,
    MARKER_CUBE,
    MARKER_DELETE,
    MARKER_DELETEALL,
    read_candidates,
    read_look_at,
    read_map,
    read_markers,
    read_pose,
    stamp_ns,
    yaw_of_quaternion,
)
from alcon.ros.ros1_messages import (
    candidates_message,
    detection_markers,
    goal_message,
    look_at_message,
    make_header,
    map_message,
    pose_message,
    quaternion_of_yaw,
)
from alcon.world.map_io import RosMap

STAMP = 1_700_000_000_123_456_789


def a_map(res: float = 0.05) -> RosMap:
    data = np.full((4, 6), -1, dtype=np.int8)
    data[1:3, 1:5] = 0
    data[0, :] = 100
    return RosMap(data, res, (-1.5, 2.25, 0.0))


def test_the_marker_constants_are_the_message_types() -> None:
    assert (Marker.ADD, Marker.MODIFY, Marker.DELETE, Marker.DELETEALL, Marker.CUBE) == (
        MARKER_ADD, MARKER_ADD, MARKER_DELETE, MARKER_DELETEALL, MARKER_CUBE)


@pytest.mark.parametrize("cls", [OccupancyGrid, numpy_msg(OccupancyGrid)])
def test_a_map_survives_the_wire_cell_for_cell(cls) -> None:
    m = a_map()
    msg = wire(map_message(m, STAMP, "map", cls), cls)
    back = read_map(msg)
    assert np.array_equal(back.data, m.data) and back.origin == m.origin
    assert back.resolution == 0.05  # float32 on the wire; read as the decimal it was
    assert stamp_ns(msg.header) == STAMP and msg.header.frame_id == "map"
    assert (msg.info.width, msg.info.height) == (6, 4)


def broken(change) -> OccupancyGrid:
    msg = wire(map_message(a_map(), STAMP, "map"))
    change(msg)
    return msg


@pytest.mark.parametrize(("change", "says"), [
    (lambda m: setattr(m, "data", m.data[:-1]), "holds 23 cells, not width x height = 6 x 4 = 24"),
    (lambda m: setattr(m.info, "resolution", 0.0), "resolution must be > 0 m"),
    (lambda m: setattr(m.info, "resolution", math.nan), "resolution must be finite"),
    (lambda m: setattr(m.info, "width", 0), "is empty"),
    (lambda m: setattr(m.info.origin.position, "x", math.inf), "origin x must be finite"),
    (lambda m: setattr(m.info.origin, "orientation", quaternion_of_yaw(0.3)), "origin is rotated"),
    (lambda m: setattr(m, "data", (101,) + tuple(m.data)[1:]), "must be -1 (unknown) or 0..100"),
])
def test_a_broken_map_is_refused_with_its_problem(change, says: str) -> None:
    with pytest.raises(AlconError, match=says.replace("(", r"\(").replace(")", r"\)").replace("+", r"\+")):
        read_map(broken(change), "internal map")


def test_a_zero_quaternion_origin_is_no_rotation() -> None:
    msg = broken(lambda m: setattr(m.info.origin, "orientation", Quaternion(0, 0, 0, 0)))
    assert read_map(msg).origin == (-1.5, 2.25, 0.0)


def test_a_pose_keeps_its_heading_and_a_bad_one_is_refused() -> None:
    for yaw in (0.0, 1.0, -3.0, 7.5):
        stamp, (x, y, back) = read_pose(wire(pose_message((1.25, -2.0, yaw), STAMP, "map")))
        assert (stamp, x, y) == (STAMP, 1.25, -2.0)
        assert abs(math.remainder(back - yaw, 2 * math.pi)) < 1e-12
    _, (x, y, yaw) = read_pose(wire(goal_message((3.0, 4.0), -1.5, STAMP, "map")))
    assert (x, y) == (3.0, 4.0) and yaw == pytest.approx(-1.5, abs=1e-12)
    nan = pose_message((1.0, 2.0, 0.0), STAMP, "map")
    nan.pose.position.y = math.nan
    with pytest.raises(AlconError, match="pose's y must be finite"):
        read_pose(nan)
    zero = PoseStamped(header=make_header(STAMP, "map"))
    with pytest.raises(AlconError, match="zero quaternion"):
        read_pose(zero)
    tilted = Quaternion(*np.array([0.1, 0.2, math.sin(0.4), math.cos(0.4)]) / np.linalg.norm([0.1, 0.2, math.sin(0.4), math.cos(0.4)]))
    assert -math.pi <= yaw_of_quaternion(tilted) <= math.pi


def test_an_absent_look_at_point_crosses_the_wire_as_nan_and_comes_back_none() -> None:
    none = wire(look_at_message(None, STAMP, "map"))
    assert all(math.isnan(v) for v in (none.point.x, none.point.y, none.point.z))
    assert read_look_at(none) == (STAMP, None)
    assert read_look_at(wire(look_at_message((1.5, -2.0), STAMP, "map"))) == (STAMP, (1.5, -2.0))
    half = PointStamped(make_header(STAMP, "map"), Point(math.nan, 0.5, 0.0))
    with pytest.raises(AlconError, match="look-at point's x must be finite"):
        read_look_at(wire(half))


def test_detections_survive_the_wire_and_markers_follow_rviz() -> None:
    dets = [ObjectDetection("sofa", (1.0, 2.0), (0.8, 0.4), id=3), ObjectDetection("kitchen", (4.0, 1.0), (3.0, 2.0), kind="room", id=3)]
    updates, problems = read_markers(wire(detection_markers(dets, STAMP, "map")))
    assert not problems
    assert [u.action for u in updates] == ["clear", "set", "set"] and all(u.stamp == STAMP for u in updates)
    assert [u.detection for u in updates[1:]] == dets  # the same id in two namespaces: two instances
    header = make_header(STAMP, "map")
    by_ns = Marker(header=header, ns="chair", id=1, action=Marker.ADD)
    by_ns.scale.x = by_ns.scale.y = 0.5
    nameless = Marker(header=header, ns="", id=2, action=Marker.ADD)
    gone = Marker(header=header, ns="chair", id=1, action=Marker.DELETE)
    updates, problems = read_markers(wire(MarkerArray([by_ns, nameless, gone])))
    assert updates[0].detection is not None and updates[0].detection.label == "chair"
    assert [u.action for u in updates] == ["set", "delete"]
    assert len(problems) == 1 and "marker 1 (ns '', id 2) has no label" in problems[0]


def test_the_task_survives_the_wire() -> None:
    cands = [Candidate(1.0, 2.0, "bed", 0.5), Candidate(-3.0, 0.5, "tv", 2.0)]
    msg = wire(candidates_message(cands, STAMP, "map"))
    assert stamp_ns(msg.header) == STAMP
    assert read_candidates(msg, ["bed", "tv"], [0.5, 2.0]) == cands
