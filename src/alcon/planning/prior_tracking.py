"""Prior tracking: where the robot stands on a mapped prior, decision by decision [beyond] (issue 25).

A mapped prior is exact where the robot starts and increasingly bent farther back along the route
that made it (SPEC §4.1): no single transform aligns all of it, and a search for the PVP's window
within K (:func:`~alcon.planning.prior_registration.register_prior`) finds false matches when K is
large. Near the robot, though, one rigid transform does align it, and between two decisions it
changes by little more than the odometry's drift over a few metres. So the robot can *track*
itself on the prior, as a localiser tracks a pose on a map:

* the transform starts as the identity (the prior is exact at the start);
* at each decision the prior's window around the robot, placed by the last transform
  (:func:`warp_prior`), is registered against the internal map with a search of
  ``search_m`` and ``rotation_deg`` only (:func:`track_prior`);
* a registration that fits, overlaps enough and fits nowhere else nearly as well (the gate of
  ``alcon+reg``'s PVP windows) moves the transform; any other leaves it (a corridor is ambiguous
  along its length, a changed room does not fit).

The transform then tells where a prior point near the robot lies in the internal map, and
so where the prior's own route to a predicted PVP leads from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alcon.planning.prior_registration import Registration, RegistrationConfig, RigidTransform, register_prior, warp_prior
from alcon.world.grid import GridFrame


@dataclass(frozen=True)
class TrackingConfig:
    """Parameters of :func:`track_prior` [ours]."""

    window_radius_m: float = 6.0
    """The prior's cells within this distance of the robot are registered: the window of
    ``alcon+reg``'s PVP registration, a room and the corridor before it."""
    search_m: float = 1.0
    """Translations are searched within this of the last transform: the odometry's drift over a
    decision's few metres is centimetres, but a transform left unmoved through a corridor has the
    corridor's length to catch up."""
    rotation_deg: float = 6.0
    """Rotations are searched within ± this of the last transform (the heading bias of 0.16°/m
    over tens of metres without a fit)."""
    min_overlap: int = 100
    """A registration moves the transform when at least this many window cells (10 m of wall)
    land on known internal cells ..."""
    max_runner_up: float = 0.05
    """... and no pose farther than the registration's ``exclusion_m`` scores within this share of it."""


def track_prior(
    transform: RigidTransform, internal_cells: NDArray[np.uint8], prior_cells: NDArray[np.uint8], frame: GridFrame,
    robot_xy: ArrayLike, config: TrackingConfig = TrackingConfig(),
) -> tuple[RigidTransform, Registration | None]:
    """One tracking step (module docstring): the transform after registering the prior's window
    around ``robot_xy`` (m), placed by ``transform``, against the internal map; and the
    registration (None where the window or the overlap was too small), which moved the transform
    only where it passed the gate."""
    robot = np.asarray(robot_xy, dtype=np.float64).reshape(2)
    placed = warp_prior(prior_cells, frame, transform, robot, config.window_radius_m + config.search_m + 0.5)
    search = RegistrationConfig(window_radius_m=config.window_radius_m, margin_m=0.0, rotation_max_deg=config.rotation_deg)
    reg = register_prior(internal_cells, placed, frame, robot, config.search_m, search)
    if reg is not None and passes(reg, config):
        return transform.then(reg), reg
    return transform, reg


def passes(registration: Registration, config: TrackingConfig = TrackingConfig()) -> bool:
    """Whether a tracking registration moves the transform: it fits, overlaps enough and fits
    nowhere else nearly as well."""
    r = registration
    return r.fits and r.overlap >= config.min_overlap and r.runner_up <= config.max_runner_up
