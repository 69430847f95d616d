"""The robot and its sensing: the one source of every sensing constant (SPEC §2, §3).

The scene's sensor and success regions, the simulation's detection and recognition, and the
planners that reason about what the robot could have seen all read one :class:`RobotModel`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import ndtri

from alcon.sim.detection import DetectionConfig
from alcon.sim.sensing import SensorModel
from alcon.sim.sensor import FovConfig
from alcon.world.traversability import ROBOT_RADIUS_M

FACTOR_QUANTILES: int = 64
"""Equal-weight quantiles of the log-normal detectability factor in an expected probability [ours]:
midpoint quantiles, not Gauss-Hermite nodes, because the range cap puts a kink in the integrand."""


@dataclass(frozen=True)
class RobotModel:
    """The robot's body and sensing (SPEC §2, §3)."""

    fov: SensorModel = FovConfig()
    """The camera: a sensor model, its range and opening angle (the paper's field of view by
    default). Its range also caps the detection range."""
    recognition_radius_m: float = 1.6
    """The target instance is recognised when visible within this distance: the success radius (paper)."""
    radius_m: float = ROBOT_RADIUS_M
    """The robot disc's radius (SPEC §2)."""
    detection: DetectionConfig = DetectionConfig()
    """The object detection model (SPEC §3)."""

    def __post_init__(self) -> None:
        if not 0.0 < self.recognition_radius_m <= self.fov.range_m:
            raise ValueError(f"recognition radius {self.recognition_radius_m} m must be in (0, {self.fov.range_m}] m, the FOV range")
        if not self.radius_m > 0.0:
            raise ValueError(f"robot radius must be > 0 m, got {self.radius_m}")

    def detection_probability(
        self, diag_m: ArrayLike, distance_m: ArrayLike, share: ArrayLike | None = None, factor: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """One view's detection probability of objects of box diagonal ``diag_m`` at ``distance_m``
        (broadcast), the range capped by the FOV's (:meth:`DetectionConfig.probability`)."""
        return self.detection.probability(diag_m, distance_m, self.fov.range_m, share, factor)

    def expected_detection_probability(self, diag_m: ArrayLike, distance_m: ArrayLike) -> NDArray[np.float64]:
        """:meth:`detection_probability` of a wholly visible object whose detectability factor is
        not known: the mean over the factor's log-normal law, at :data:`FACTOR_QUANTILES` quantiles."""
        diag = np.asarray(diag_m, dtype=np.float64)
        dist = np.asarray(distance_m, dtype=np.float64)
        sigma = self.detection.detectability_sigma
        if sigma <= 0.0:
            return self.detection_probability(diag, dist)
        z = ndtri((np.arange(FACTOR_QUANTILES) + 0.5) / FACTOR_QUANTILES)
        factor = np.exp(sigma * z)
        return np.asarray(self.detection_probability(diag[..., None], dist[..., None], factor=factor).mean(axis=-1))

