"""The robot's views, from the pose stream a robot stack has (SPEC §14; :mod:`alcon.sim.views`).

A robot reports the poses at which its camera took views: one at a time between decisions
(:meth:`PoseViews.observe`, at the view rate, stamps never going back), or all at once with a
decision (its pose history), and the decision's own pose. :class:`PoseViews` puts them on the
planning grid, into the simulator's one record of views (:class:`~alcon.sim.views.ViewRecord`):
visited cells, and view distances derived with the camera model on the internal map when a
planner reads them (:class:`~alcon.sim.views.PendingViews`). When the planning grid grows, the
record moves with it.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError, finite
from alcon.sim.robot import RobotModel
from alcon.sim.views import PendingViews, ViewRecord
from alcon.world.grid import GridFrame
from alcon.world.occupancy import OccupancyMap

Pose = tuple[float, float, float]
"""A robot pose: x (m), y (m), yaw (rad), in the internal map's frame."""


YAW_LIMIT_RAD: float = 2.0 * math.pi
"""A yaw beyond ±2π is refused: radians are expected, and most headings in degrees lie beyond it."""


def read_pose(value: Any, what: str = "pose") -> Pose:
    """``value`` as a finite (x, y, yaw) with yaw in [−2π, 2π], or an :class:`~alcon.errors.AlconError`
    naming ``what``."""
    try:
        x, y, yaw = value
    except (TypeError, ValueError):
        raise AlconError(f"{what} must be (x m, y m, yaw rad), got {value!r}") from None
    pose = finite(x, f"{what} x"), finite(y, f"{what} y"), finite(yaw, f"{what} yaw")
    if abs(pose[2]) > YAW_LIMIT_RAD:
        raise AlconError(f"{what} yaw {pose[2]:g} lies outside [-2π, 2π]: radians expected (a heading in degrees? "
                         f"multiply by π/180)")
    return pose


def read_history(poses: Iterable[Any], on: OccupancyMap) -> list[Pose]:
    """A decision's pose history, each pose finite and on the internal map ``on``."""
    history = [read_pose(q, f"pose history entry {i}") for i, q in enumerate(poses)]
    for i, q in enumerate(history):
        if not on.contains_xy(q[0], q[1]):
            raise AlconError(f"pose history entry {i} ({q[0]:g}, {q[1]:g}) lies outside the internal map")
    return history


class PoseViews:
    """The views of one task: those observed since the last decision, and the record on the planning grid."""

    def __init__(self, robot: RobotModel):
        self.robot = robot
        """The camera model the views are derived with."""
        self.record: ViewRecord | None = None
        """The record on the planning grid; None until the grid is placed (:meth:`place`)."""
        self._observed: list[Pose] = []
        self._last_stamp = -math.inf
        self._last_map: OccupancyMap | None = None

    def observe(self, pose: Any, stamp: float | None = None) -> None:
        """A view taken at ``pose``; ``stamp`` (s), if given, must not go back in time, and the pose
        must lie on the internal map of the last decision. It joins the record at the next :meth:`add`."""
        p = read_pose(pose)
        t = self._last_stamp if stamp is None else finite(stamp, "stamp")
        if t < self._last_stamp:
            raise AlconError(f"pose stamp {t} is older than the last one ({self._last_stamp})")
        if self._last_map is not None and not self._last_map.contains_xy(p[0], p[1]):
            raise AlconError(f"pose ({p[0]:g}, {p[1]:g}) lies outside the internal map")
        self._observed.append(p)
        self._last_stamp = t

    def place(self, frame: GridFrame, shift: tuple[int, int] = (0, 0)) -> None:
        """Put the record on the planning grid ``frame``: a fresh one the first time, else the record
        moved by ``shift`` (rows, cols) onto the grown grid."""
        if self.record is None:
            self.record = ViewRecord(frame.shape, frame.resolution_m, self.robot)
        else:
            self.record = self.record.moved(shift, frame.shape)

    def add(self, frame: GridFrame, history: list[Pose], pose: Pose, on: OccupancyMap) -> None:
        """A decision's views, in order: those observed since the last, ``history``, and ``pose``;
        ``on`` is the decision's internal map, on which the next observed poses must lie. Poses off
        the planning grid are ignored, with a warning."""
        assert self.record is not None, "place the record on the planning grid first"
        views = np.array([*self._observed, *history, pose], dtype=np.float64)
        self._observed = []
        cells = frame.world_to_cell(views[:, :2])
        inside = frame.contains(cells)
        if not inside.all():
            warnings.warn(f"{int((~inside).sum())} view pose(s) lie outside the planning frame; ignored", stacklevel=3)
        for (r, c), heading in zip(cells[inside].tolist(), views[inside, 2].tolist(), strict=True):
            self.record.add((r, c), heading)
        self._last_map = on

    @property
    def visited_cells(self) -> NDArray[np.int64]:
        """``(n, 2)`` planning cells of the view poses, in first-visit order."""
        assert self.record is not None
        return self.record.visited_cells

    def pending(self, cells: NDArray[np.uint8]) -> PendingViews:
        """The view distances, derived on the planning grid's live ``cells`` when read."""
        assert self.record is not None
        return PendingViews(self.record, cells)
