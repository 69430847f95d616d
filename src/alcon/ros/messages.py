"""Conversions between ROS 1 messages and the waypoint planner's types (SPEC §14).

Pure functions on the generated message classes (``genpy``): no node and no master are needed, so
they are tested on their own. Every reader validates and raises one :class:`~alcon.errors.AlconError`
naming the problem; the node logs it as one line and drops the message.

Stamps are integer nanoseconds (``header.stamp.to_nsec()``), exact where float seconds are not.
Frames are not transformed: every message is taken in the internal map's frame.

Encodings beyond the message types' own fields:

* **detections** (``visualization_msgs/MarkerArray``): a marker's ``text`` is the label, or else its
  ``ns``; ``pose.position`` the box centre, ``scale`` x/y its size, ``id`` the instance (unique
  across namespaces). A marker in the namespace :data:`ROOM_NS` is a room cue, its ``text`` the room
  type. ``ADD``/``MODIFY`` sets a marker, ``DELETE`` removes it, ``DELETEALL`` clears them all, as
  RViz does; an array's stamp is its newest marker's, so a publisher of complete sets sends a
  ``DELETEALL`` marker stamped with the set's time first (also when the set is empty);
* **the task** (``geometry_msgs/PoseArray``): one pose per PVP candidate (position only), with the
  labels and K as ROS parameters (:func:`read_candidates`);
* **the look-at point** (``geometry_msgs/PointStamped``): published with every goal, stamped alike;
  the goal's own position when the waypoint has no point to face.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import genpy
import numpy as np
from geometry_msgs.msg import Point, PointStamped, PoseArray, PoseStamped, Quaternion
from geometry_msgs.msg import Pose as PoseMsg
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from alcon.errors import AlconError, finite
from alcon.planners.waypoint import Candidate, ObjectDetection, Pose, float32_decimal
from alcon.world.map_io import RosMap, rosmap_to_grid

ROOM_NS: str = "room"
"""Marker namespace of room cues (their ``text`` is the room type)."""
OBJECT_NS: str = "objects"
"""Marker namespace :func:`detection_markers` gives objects (their ``text`` is the label)."""
_ROTATION_TOL = 1e-9


# ----------------------------------------------------------------------------------------- stamps, angles


def stamp_ns(header: Any) -> int:
    """A header's stamp in nanoseconds."""
    return int(header.stamp.secs) * 1_000_000_000 + int(header.stamp.nsecs)


def make_header(stamp: int, frame_id: str) -> Header:
    """A header stamped ``stamp`` (ns)."""
    return Header(stamp=genpy.Time(stamp // 1_000_000_000, stamp % 1_000_000_000), frame_id=frame_id)


def quaternion_of_yaw(yaw_rad: float) -> Quaternion:
    """The rotation by ``yaw_rad`` about z."""
    return Quaternion(0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0))


def _unit(q: Any, what: str, zero_is_identity: bool = False) -> tuple[float, float, float, float]:
    x, y, z, w = (finite(getattr(q, k), f"{what} orientation {k}") for k in "xyzw")
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n < 1e-9:
        if zero_is_identity:
            return 0.0, 0.0, 0.0, 1.0
        raise AlconError(f"{what} orientation is not a rotation (a zero quaternion)")
    return x / n, y / n, z / n, w / n


def yaw_of_quaternion(q: Any, what: str = "pose") -> float:
    """The heading (rad) of an orientation: its rotation about z, roll and pitch dropped."""
    x, y, z, w = _unit(q, what)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# ----------------------------------------------------------------------------------------- maps


class _Cells(np.ndarray):
    """int8 cells the ``rospy.numpy_msg`` classes can write: Debian's genpy calls
    ``ndarray.tostring``, which numpy 2 no longer has."""

    def tostring(self) -> bytes:
        return self.tobytes()


def map_message(m: RosMap, stamp: int, frame_id: str, cls: Any = OccupancyGrid) -> Any:
    """A ``nav_msgs/OccupancyGrid`` of a map (row 0 = min y, as both store it); ``cls`` may be the
    ``rospy.numpy_msg`` variant, which serialises the data without a Python list."""
    msg = cls()
    msg.header = make_header(stamp, frame_id)
    info = msg.info
    info.map_load_time = msg.header.stamp
    info.resolution = float(m.resolution)
    info.width, info.height = m.width, m.height
    info.origin = PoseMsg(Point(float(m.origin[0]), float(m.origin[1]), 0.0), quaternion_of_yaw(float(m.origin[2])))
    msg.data = np.ascontiguousarray(m.data, dtype=np.int8).reshape(-1).view(_Cells)
    return msg


def read_map(msg: Any, what: str = "map") -> RosMap:
    """The :class:`RosMap` of a ``nav_msgs/OccupancyGrid``, validated: resolution > 0, data of
    width x height cells in -1..100, a finite, unrotated origin. The resolution, a float32 on the
    wire, is read as the shortest decimal that gives it."""
    try:
        info, data = msg.info, msg.data
        res = float32_decimal(finite(info.resolution, f"the {what}'s resolution"))
        width, height = int(info.width), int(info.height)
        position, orientation = info.origin.position, info.origin.orientation
    except AttributeError as err:
        raise AlconError(f"the {what} is not a nav_msgs/OccupancyGrid ({err})") from None
    if res <= 0:
        raise AlconError(f"the {what}'s resolution must be > 0 m, got {res:g}")
    if width <= 0 or height <= 0:
        raise AlconError(f"the {what} is empty ({width} x {height} cells)")
    cells = np.frombuffer(data, dtype=np.int8) if isinstance(data, (bytes, bytearray)) else np.asarray(data)
    if cells.size != width * height:
        raise AlconError(f"the {what}'s data holds {cells.size} cells, not width x height = {width} x {height} = {width * height}")
    if cells.dtype.kind not in "iu":
        raise AlconError(f"the {what}'s data must be integer occupancy, got {cells.dtype}")
    if cells.size and (int(cells.min()) < -1 or int(cells.max()) > 100):
        raise AlconError(f"the {what}'s data must be -1 (unknown) or 0..100, found {int(cells.min())}..{int(cells.max())}")
    ox, oy = finite(position.x, f"the {what}'s origin x"), finite(position.y, f"the {what}'s origin y")
    qx, qy, qz, qw = _unit(orientation, f"the {what}'s origin", zero_is_identity=True)
    if abs(qx) > _ROTATION_TOL or abs(qy) > _ROTATION_TOL or abs(qz) > _ROTATION_TOL:
        yaw = math.degrees(math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)))
        raise AlconError(f"the {what}'s origin is rotated (yaw {yaw:.3g} deg); only an unrotated origin is supported")
    return RosMap(cells.astype(np.int8, copy=False).reshape(height, width), res, (ox, oy, 0.0))


def map_geometry(m: RosMap) -> tuple[int, int, float, float, float]:
    """(width, height, resolution, origin x, origin y): what a size change changes."""
    return m.width, m.height, m.resolution, m.origin[0], m.origin[1]


def cell_class_at(m: RosMap, xy: tuple[float, float]) -> int | None:
    """The class (``FREE``, ``OCCUPIED`` or ``UNKNOWN`` of :mod:`alcon.world.grid`) of the map's cell
    at ``xy``, as the planner classifies it; None when ``xy`` lies outside the map."""
    c = math.floor((xy[0] - m.origin[0]) / m.resolution)
    r = math.floor((xy[1] - m.origin[1]) / m.resolution)
    if not (0 <= r < m.height and 0 <= c < m.width):
        return None
    cell = RosMap(m.data[r : r + 1, c : c + 1], m.resolution, (0.0, 0.0, 0.0),
                  occupied_thresh=m.occupied_thresh, free_thresh=m.free_thresh)
    return int(rosmap_to_grid(cell).cells[0, 0])


# ----------------------------------------------------------------------------------------- poses


def pose_message(pose: Pose, stamp: int, frame_id: str) -> PoseStamped:
    """A ``geometry_msgs/PoseStamped`` of a pose (x m, y m, yaw rad)."""
    x, y, yaw = pose
    return PoseStamped(make_header(stamp, frame_id), PoseMsg(Point(float(x), float(y), 0.0), quaternion_of_yaw(float(yaw))))


def read_pose(msg: Any, what: str = "pose") -> tuple[int, Pose]:
    """(stamp ns, (x, y, yaw)) of a ``geometry_msgs/PoseStamped``; finite, with a real rotation."""
    try:
        p, q, stamp = msg.pose.position, msg.pose.orientation, stamp_ns(msg.header)
    except AttributeError as err:
        raise AlconError(f"the {what} is not a geometry_msgs/PoseStamped ({err})") from None
    x, y = finite(p.x, f"the {what}'s x"), finite(p.y, f"the {what}'s y")
    return stamp, (x, y, yaw_of_quaternion(q, f"the {what}'s"))


def goal_message(xy: tuple[float, float], yaw_rad: float, stamp: int, frame_id: str) -> PoseStamped:
    """The goal for ``move_base_simple/goal``."""
    return pose_message((xy[0], xy[1], yaw_rad), stamp, frame_id)


def look_at_message(xy: tuple[float, float], stamp: int, frame_id: str) -> PointStamped:
    """The point to face on arrival (the goal's own position: none in particular)."""
    return PointStamped(make_header(stamp, frame_id), Point(float(xy[0]), float(xy[1]), 0.0))


def read_point(msg: Any, what: str = "point") -> tuple[int, tuple[float, float]]:
    """(stamp ns, (x, y)) of a ``geometry_msgs/PointStamped``."""
    try:
        p, stamp = msg.point, stamp_ns(msg.header)
    except AttributeError as err:
        raise AlconError(f"the {what} is not a geometry_msgs/PointStamped ({err})") from None
    return stamp, (finite(p.x, f"the {what}'s x"), finite(p.y, f"the {what}'s y"))


# ----------------------------------------------------------------------------------------- detections


@dataclass(frozen=True)
class MarkerUpdate:
    """What one marker does to the set of detections."""

    action: Literal["set", "delete", "clear"]
    key: tuple[str, int]
    """(ns, id): the marker's identity, as RViz keys it."""
    stamp: int
    """The marker's stamp (ns)."""
    detection: ObjectDetection | None = None
    """The detection a ``set`` marker carries."""


def detection_markers(detections: Sequence[ObjectDetection], stamp: int, frame_id: str) -> MarkerArray:
    """The complete set of detections as a ``MarkerArray``: a ``DELETEALL`` marker, then one cube per
    detection (``text`` = label; ``ns`` :data:`OBJECT_NS` or :data:`ROOM_NS`; ``id`` = the instance)."""
    header = make_header(stamp, frame_id)
    markers = [Marker(header=header, action=Marker.DELETEALL)]
    for i, d in enumerate(detections):
        m = Marker(header=header, ns=ROOM_NS if d.kind == "room" else OBJECT_NS, id=i if d.id is None else int(d.id),
                   type=Marker.CUBE, action=Marker.ADD, text=d.label)
        m.pose = PoseMsg(Point(float(d.center_xy[0]), float(d.center_xy[1]), 0.0), Quaternion(0.0, 0.0, 0.0, 1.0))
        m.scale.x, m.scale.y, m.scale.z = float(d.size_xy[0]), float(d.size_xy[1]), 0.5
        m.color.r, m.color.g, m.color.b, m.color.a = (0.2, 0.4, 1.0, 0.5) if d.kind == "room" else (1.0, 0.5, 0.0, 0.8)
        markers.append(m)
    return MarkerArray(markers)


def read_markers(msg: Any) -> tuple[list[MarkerUpdate], list[str]]:
    """The updates of a ``MarkerArray``, in order, and one problem per marker that was skipped."""
    updates: list[MarkerUpdate] = []
    problems: list[str] = []
    for i, m in enumerate(getattr(msg, "markers", ())):
        try:
            key, stamp, action = (str(m.ns), int(m.id)), stamp_ns(m.header), int(m.action)
        except (AttributeError, TypeError, ValueError) as err:
            problems.append(f"marker {i} is not a visualization_msgs/Marker ({err})")
            continue
        if action == Marker.DELETEALL:
            updates.append(MarkerUpdate("clear", key, stamp))
            continue
        if action == Marker.DELETE:
            updates.append(MarkerUpdate("delete", key, stamp))
            continue
        if action != Marker.ADD:  # MODIFY is ADD's value
            problems.append(f"marker {i} (ns '{key[0]}', id {key[1]}) has an unknown action {action}")
            continue
        room = key[0] == ROOM_NS
        label = str(m.text).strip() or ("" if room else key[0].strip())
        if not label:
            problems.append(f"marker {i} (ns '{key[0]}', id {key[1]}) has no label (neither text nor ns)")
            continue
        try:
            center = (finite(m.pose.position.x, "centre x"), finite(m.pose.position.y, "centre y"))
            size = (finite(m.scale.x, "scale x"), finite(m.scale.y, "scale y"))
        except AlconError as err:
            problems.append(f"marker {i} ({label}): {err}")
            continue
        if size[0] < 0 or size[1] < 0:
            problems.append(f"marker {i} ({label}): scale must not be negative, got {size}")
            continue
        det = ObjectDetection(label, center, size, kind="room" if room else "object", id=key[1])
        updates.append(MarkerUpdate("set", key, stamp, det))
    return updates, problems


# ----------------------------------------------------------------------------------------- the task


def candidates_message(candidates: Sequence[Candidate], stamp: int, frame_id: str) -> PoseArray:
    """The task's PVP candidates as a ``PoseArray`` (the labels and K go to parameters)."""
    poses = [PoseMsg(Point(float(c.x), float(c.y), 0.0), Quaternion(0.0, 0.0, 0.0, 1.0)) for c in candidates]
    return PoseArray(make_header(stamp, frame_id), poses)


def read_candidates(msg: Any, labels: Any, k_m: Any) -> list[Candidate]:
    """The candidates of a ``PoseArray``: pose i's position, ``labels[i]`` and K (one number for
    all, or a list with one per pose)."""
    poses = list(getattr(msg, "poses", ()))
    if not poses:
        raise AlconError("the task has no candidate (an empty PoseArray)")
    if isinstance(labels, str) or not isinstance(labels, Sequence) or len(labels) != len(poses):
        raise AlconError(f"the candidate labels must be a list of {len(poses)} strings (one per pose), got {labels!r}")
    if isinstance(k_m, (int, float)) and not isinstance(k_m, bool):
        ks: list[Any] = [k_m] * len(poses)
    elif isinstance(k_m, Sequence) and not isinstance(k_m, str) and len(k_m) == len(poses):
        ks = list(k_m)
    else:
        raise AlconError(f"the candidates' K must be a number or a list of {len(poses)} numbers (m), got {k_m!r}")
    out = []
    for i, (p, label, k) in enumerate(zip(poses, labels, ks, strict=True)):
        if not isinstance(label, str) or not label.strip():
            raise AlconError(f"candidate {i} has no label")
        kk = finite(k, f"candidate {i}'s K")
        if kk < 0:
            raise AlconError(f"candidate {i}'s K must be >= 0 m, got {kk:g}")
        out.append(Candidate(finite(p.position.x, f"candidate {i}'s x"), finite(p.position.y, f"candidate {i}'s y"), label, kk))
    return out
