"""Object and room detection (SPEC §3).

An object is a candidate when any of its cells is visible. It is then detected with a
probability that falls with distance relative to its size [ours]: the detection range is
``range_per_size_m`` times the box diagonal, clipped to ``[min_range_m, FOV range]`` (the range of
the :class:`~alcon.sim.robot.RobotModel`'s field of view), and the probability drops smoothly
past it. Large objects and rooms are seen from afar, small ones only close, as in the paper's
kitchen/coffee-maker example. Two refinements [ours]: the size that sets the range is scaled by
the *visible share* of the object's angular width in this view (an object half hidden behind a
door frame, or cut by the FOV edge, must be approached closer), and each object draws one
log-normal *detectability* factor on its range per episode (σ = ``detectability_sigma``), so that
a missed detection tends to repeat from view to view instead of being undone by the next view
0.25 m later. A room's type is detected once a share of its free cells has been observed, at the
centroid of what has been seen of it. The target instance itself is recognised by the success
rule, not by this model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alcon.world.workspace import Workspace

if TYPE_CHECKING:  # robot.py builds on this module's DetectionConfig
    from alcon.sim.robot import RobotModel


@dataclass(frozen=True)
class DetectionConfig:
    """Detection model parameters [ours]."""

    p_max: float = 0.95
    """Detection probability of an object well inside its range (the rest are missed detections)."""
    range_per_size_m: float = 3.0
    """Detection range per metre of box diagonal."""
    min_range_m: float = 0.8
    """Every visible object is detectable at least this close."""
    falloff_m: float = 0.3
    """Width of the logistic fall-off past the range."""
    room_share: float = 0.3
    """Share of a room's free cells that must be observed before its type is detected."""
    room_min_cells: int = 20
    """A room cue also needs at least this many observed cells (0.2 m² at 0.1 m)."""
    detectability_sigma: float = 0.3
    """σ of the per-episode log-normal factor on each object's range; 0 turns it off."""
    visible_share: bool = True
    """Scale the size by the visible share of the object's angular width."""

    def probability(
        self, diag_m: ArrayLike, distance_m: ArrayLike, range_cap_m: float,
        share: ArrayLike | None = None, factor: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """One view's detection probability of objects of box diagonal ``diag_m`` at ``distance_m``.

        ``share`` scales the size, ``factor`` the range (both default 1); the range never exceeds
        ``range_cap_m``, the sensor's. The one formula of the model: the simulator draws from it
        and the planners that reason about missed detections read it.
        """
        size_m = np.asarray(diag_m, dtype=np.float64) * (1.0 if share is None else np.asarray(share, dtype=np.float64))
        range_m = np.clip(self.range_per_size_m * size_m, self.min_range_m, range_cap_m)
        range_m = np.minimum(range_m * (1.0 if factor is None else np.asarray(factor, dtype=np.float64)), range_cap_m)
        return np.asarray(self.p_max / (1.0 + np.exp((np.asarray(distance_m, dtype=np.float64) - range_m) / self.falloff_m)))


@dataclass
class Detection:
    """A detected object or room cue, in the map frame."""

    label: str
    """Object label or room type."""
    center_xy: tuple[float, float]
    """Object centre, or the centroid of the room's observed cells (m)."""
    size_xy: tuple[float, float]
    """Object box size (m); a room's observed extent."""
    kind: str
    """``"object"`` or ``"room"``."""
    source_id: int
    """Object id or room id in the workspace."""
    first_seen: int
    """Decision index at which it was first detected."""


@dataclass
class Detector:
    """Accumulates detections over an episode."""

    workspace: Workspace
    robot: RobotModel
    """The robot's detection model and the FOV range that caps it."""
    objects: dict[int, Detection] = field(default_factory=dict)
    rooms: dict[int, Detection] = field(default_factory=dict)
    factors: dict[int, float] = field(default_factory=dict)
    """Per-episode detectability factor of each object met so far."""

    def __post_init__(self) -> None:
        ws = self.workspace
        self._object_id = ws.object_id_map()
        self._diag_m = np.array([math.hypot(*o.size_xy) for o in ws.objects])
        if ws.room_ids is not None and ws.rooms:
            free = ws.grid.free
            self._room_total: NDArray[np.int64] | None = np.bincount(ws.room_ids[free].ravel(), minlength=len(ws.rooms) + 1)
            self._room_seen = np.zeros_like(self._room_total)
            self._room_sum = np.zeros((len(ws.rooms) + 1, 2))
            self._room_seen_mask = np.zeros(ws.grid.shape, dtype=bool)
        else:
            self._room_total = None

    def detection_probability(
        self,
        object_ids: NDArray[np.int64],
        distance_m: NDArray[np.float64],
        share: NDArray[np.float64] | None = None,
        factor: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Per-view probability of workspace objects; ``share`` scales the size, ``factor`` the range (both default 1)."""
        return self.robot.detection_probability(self._diag_m[object_ids], distance_m, share, factor)

    def _visible_share(
        self, ids: NDArray[np.int64], cells: NDArray[np.int64], cell_ids: NDArray[np.int64], robot_xy: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Angular width of each object's visible cells over that of its whole box, in [0, 1]."""
        ws = self.workspace
        res = ws.grid.resolution_m
        xy = ws.grid.cell_to_world(cells) - robot_xy
        out = np.ones(len(ids))
        for k, i in enumerate(ids):
            o = ws.objects[int(i)]
            to_c = np.asarray(o.center_xy, dtype=float) - robot_xy
            dc = float(np.hypot(*to_c))
            if dc <= 0.5 * self._diag_m[i]:  # standing at or in it: all of it fills the view
                continue
            phi = math.atan2(to_c[1], to_c[0])
            mine = xy[cell_ids == i]
            rel = (np.arctan2(mine[:, 1], mine[:, 0]) - phi + np.pi) % (2 * np.pi) - np.pi
            span = float(rel.max() - rel.min()) + res / dc
            width = o.size_xy[0] * abs(math.sin(phi)) + o.size_xy[1] * abs(math.cos(phi))
            full = 2.0 * math.atan2(width / 2 + res / 2, dc)
            out[k] = min(1.0, span / full)
        return out

    def update(
        self, visible: NDArray[np.int64], robot_xy: NDArray[np.float64], decision: int, rng: np.random.Generator
    ) -> None:
        """Detect objects and rooms from one view (``visible`` cells, robot at ``robot_xy``)."""
        ws = self.workspace
        c = self.robot.detection
        cell_ids = self._object_id[visible[:, 0], visible[:, 1]].astype(np.int64)
        ids = np.unique(cell_ids)
        ids = np.array([i for i in ids if i >= 0 and int(i) not in self.objects], dtype=np.int64)
        if len(ids):
            dist = np.array([ws.objects[i].distance_m(robot_xy) for i in ids])
            share = self._visible_share(ids, visible, cell_ids, np.asarray(robot_xy, float)) if c.visible_share else None
            factor = None
            if c.detectability_sigma > 0:
                for i in ids:
                    if int(i) not in self.factors:
                        self.factors[int(i)] = math.exp(float(rng.normal(0.0, c.detectability_sigma)))
                factor = np.array([self.factors[int(i)] for i in ids])
            hit = rng.random(len(ids)) < self.detection_probability(ids, dist, share, factor)
            for i in ids[hit]:
                o = ws.objects[int(i)]
                self.objects[int(i)] = Detection(o.label, o.center_xy, o.size_xy, "object", o.id, decision)
        if self._room_total is not None:
            self._update_rooms(visible, decision)

    def _update_rooms(self, visible: NDArray[np.int64], decision: int) -> None:
        ws = self.workspace
        total = self._room_total
        assert ws.room_ids is not None and total is not None
        fresh = visible[~self._room_seen_mask[visible[:, 0], visible[:, 1]]]
        fresh = fresh[ws.grid.free[fresh[:, 0], fresh[:, 1]]]
        if len(fresh) == 0:
            return
        self._room_seen_mask[fresh[:, 0], fresh[:, 1]] = True
        rid = ws.room_ids[fresh[:, 0], fresh[:, 1]].astype(np.int64)
        xy = ws.grid.cell_to_world(fresh)
        n_rooms = len(ws.rooms) + 1
        self._room_seen += np.bincount(rid, minlength=n_rooms)
        self._room_sum[:, 0] += np.bincount(rid, weights=xy[:, 0], minlength=n_rooms)
        self._room_sum[:, 1] += np.bincount(rid, weights=xy[:, 1], minlength=n_rooms)
        c = self.robot.detection
        for r in np.unique(rid):
            if r == 0 or ws.rooms[r - 1].type == "unknown":
                continue
            seen = self._room_seen[r]
            if seen < c.room_min_cells or seen < c.room_share * total[r]:
                continue
            centre = (float(self._room_sum[r, 0] / seen), float(self._room_sum[r, 1] / seen))
            side = math.sqrt(seen) * ws.grid.resolution_m
            prev = self.rooms.get(int(r))
            first = prev.first_seen if prev else decision
            self.rooms[int(r)] = Detection(ws.rooms[r - 1].type, centre, (side, side), "room", int(r), first)

    @property
    def all(self) -> list[Detection]:
        return [*self.objects.values(), *self.rooms.values()]
