"""The sensor interface: what a sensor sees from a pose on a grid (SPEC §3, §4.1).

A :class:`SensorModel` is a sensor's geometry, its range and field of view, free of any grid; it
is built on an opacity grid (:meth:`SensorModel.on_grid`) into a :class:`Sensor`, which answers
what it sees from a pose: standing at the centre of a cell, facing a heading, the cells seen and
among them the opaque cells that stopped its rays. The robot's camera
(:class:`~alcon.sim.sensor.FovConfig`, SPEC §3) is the robot model's sensor model: the scene
builds it on the true and planning grids, the views (:mod:`alcon.sim.views`) on the internal map.
The mapped prior's 360 degree lidar (:class:`~alcon.sim.lidar.LidarConfig`, SPEC §4.1) is another.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from alcon.world.grid import GridFrame


@dataclass(frozen=True, eq=False)
class Sighting:
    """What one pose sees."""

    cells: NDArray[np.int64]
    """``(n, 2)`` cells seen, each once, the sensor's own cell first."""
    hit: NDArray[np.bool_]
    """``(n,)`` whether each cell is opaque, a cell that stopped a ray (never the sensor's own)."""

    @property
    def hit_cells(self) -> NDArray[np.int64]:
        """``(m, 2)`` the opaque cells seen."""
        out: NDArray[np.int64] = self.cells[self.hit]
        return out


class Sensor(ABC):
    """A sensor on one opacity grid (cells ``(row, col)``, row 0 at the minimum y)."""

    resolution_m: float
    """The grid's cell size."""

    @property
    @abstractmethod
    def range_m(self) -> float:
        """How far it sees, from its cell's centre."""

    @property
    @abstractmethod
    def fov_deg(self) -> float:
        """Its field of view, centred on the heading (360 for all round)."""

    @property
    @abstractmethod
    def nbytes(self) -> int:
        """Bytes it holds (its copy of the opacity)."""

    @abstractmethod
    def sense(self, cell: tuple[int, int], yaw_rad: float) -> Sighting:
        """What it sees standing at the centre of ``cell`` facing ``yaw_rad``: cells inside the grid."""

    @abstractmethod
    def line_of_sight(self, from_cells: NDArray[np.int64], to_cells: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether each ``to`` cell is seen from its ``from`` cell when facing it (``(n, 2)`` each)."""

    def visible_cells(self, cell: tuple[int, int], yaw_rad: float) -> NDArray[np.int64]:
        """``(n, 2)`` cells seen from ``(cell, yaw_rad)``, the sensor's own first (:meth:`sense`)."""
        return self.sense(cell, yaw_rad).cells

    def sees_any(self, cell: tuple[int, int], yaw_rad: float, cells: NDArray[np.int64]) -> bool:
        """Whether any of ``cells`` (``(n, 2)``) is among :meth:`visible_cells` of ``(cell, yaw_rad)``."""
        seen = self.visible_cells(cell, yaw_rad)
        asked = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        asked = asked[(asked >= 0).all(axis=1)]  # off the grid: never seen
        if not len(asked):
            return False
        width = int(max(seen[:, 1].max(), asked[:, 1].max())) + 1
        return bool(np.isin(asked[:, 0] * width + asked[:, 1], seen[:, 0] * width + seen[:, 1]).any())


class SensorModel(Protocol):
    """A sensor's geometry, the same on every grid: what a robot model names as its camera."""

    @property
    def range_m(self) -> float:
        """How far it sees."""
        ...

    @property
    def fov_deg(self) -> float:
        """Its field of view (360 for all round)."""
        ...

    def on_grid(self, opaque: NDArray[np.bool_], frame: GridFrame) -> Sensor:
        """The sensor on the opacity ``opaque`` (cells that block sight) of a grid placed by ``frame``."""
        ...
