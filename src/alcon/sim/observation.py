"""What a planner sees at a decision: no ground truth, only the robot's own knowledge."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from alcon.sim.detection import Detection
from alcon.sim.prior import Prior
from alcon.world.grid import Grid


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
    """``(n, 2)`` cells the robot has stood on."""
    view_distance_m: np.ndarray
    """Full-grid map of the shortest distance from which each cell has been seen (inf where
    never). A target with a cell seen from within 1.6 m would have been recognised (SPEC §3).
    A live view: do not modify."""
