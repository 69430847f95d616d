"""What a planner sees at a decision: no ground truth, only the robot's own knowledge."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alcon.sim.detection import Detection
from alcon.sim.prior import Prior
from alcon.sim.views import PendingViews
from alcon.world.grid import Grid


class _ViewDistances:
    """The descriptor behind :attr:`Observation.view_distance_m`: it holds an array, or
    :class:`~alcon.sim.views.PendingViews`, derived only when a planner reads it [ours] (only
    ``alcon+`` does; the others pay nothing for the record)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self._slot = "_" + name

    def __get__(self, obj: object | None, owner: type | None = None) -> NDArray[np.float64]:
        if obj is None:
            raise AttributeError("view_distance_m has no default")  # a required dataclass field
        value = obj.__dict__[self._slot]
        if isinstance(value, PendingViews):
            return value.array()
        out: NDArray[np.float64] = value
        return out

    def __set__(self, obj: object, value: NDArray[np.float64] | PendingViews | Any) -> None:
        obj.__dict__[self._slot] = value


@dataclass(frozen=True, eq=False)
class Observation:
    """The planner's input at one decision (SPEC §7)."""

    internal: Grid
    """The internal map built so far (a live view: do not modify)."""
    window: tuple[slice, slice]
    """Row and column slices bounding the known area; planners may work inside it."""
    cell: tuple[int, int]
    """Robot cell."""
    world_xy: tuple[float, float]
    """Robot position (m)."""
    yaw_rad: float
    """Robot heading."""
    detections: tuple[Detection, ...]
    """Objects and room cues detected so far."""
    target_labels: tuple[str, ...]
    """Label of each candidate PVP's landmark object (the ON goals)."""
    prior: Prior
    """Prior map, predicted PVP(s) and K."""
    decision: int
    """Index of this decision (0-based)."""
    visited_cells: np.ndarray
    """``(n, 2)`` cells of the robot's view poses, in first-visit order (:mod:`alcon.sim.views`)."""
    view_distance_m: _ViewDistances = _ViewDistances()
    """Full-grid map of the shortest distance from which each cell has been seen (inf where
    never), derived from the view poses on the internal map (:mod:`alcon.sim.views`); given as an
    array, or as the record's :class:`~alcon.sim.views.PendingViews`, brought up to date when read.
    A target with a cell seen from within 1.6 m would have been recognised (SPEC §3). A live view:
    do not modify."""
