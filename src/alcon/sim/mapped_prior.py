"""Mapped priors: the map a SLAM front-end builds along a drifting earlier route (SPEC §4.1).

The earlier traversal (:mod:`alcon.sim.route`) passes every candidate's PVP, the first drawn last,
travels L metres and ends at the episode's start. Its odometry estimate (:mod:`alcon.sim.odometry`)
is anchored at the true start pose. A 360° lidar (:mod:`alcon.sim.lidar`) is cast on the
prior-time world at the *true* poses, and its scans are integrated as log-odds occupancy
(:mod:`alcon.world.scan_map`) at the *estimated* poses: the prior is exact where the robot stands
and increasingly bent, stretched and doubled farther back along the route. On a log workspace
(SPEC §4.3) the traversal is a stretch of the log's own trajectory (:func:`draw_log_traversal`),
and the scans integrated are the log's real ones.

The planner is told each candidate's estimated PVP pose and K = √(5.991·λ_max(Σ)) of the
propagated relative-pose covariance from that PVP to the start. K is an honest 95% radius, not a
bound.

Every draw comes from the episode's own prior stream (:meth:`~alcon.sim.episodes.EpisodeSpec`
keys), so the rigid protocol's episodes are untouched. :func:`mapped_grid` casts and integrates
the scans of a drawn traversal; a process keeps the grids of recent episodes (:data:`GRIDS`), so
the planners of one episode share them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError
from alcon.sim.lidar import LidarConfig
from alcon.sim.odometry import OdometryConfig, pvp_covariance, radius95_m, sample_estimate, wrap_rad
from alcon.sim.route import RouteConfig, sample_route
from alcon.sim.scene import ByteLru
from alcon.world.geodesic import GridGraph
from alcon.world.grid import Grid, GridFrame
from alcon.world.log_workspace import LOG_SCAN_MAP
from alcon.world.scan_map import ScanMapConfig, integrate_scans, occupancy_grid
from alcon.world.trajectory import Trajectory

Poses = tuple[tuple[float, float, float], ...]
"""Poses (x m, y m, yaw rad) as a hashable record."""


@dataclass(frozen=True)
class MappedPriorConfig:
    """The mapped drift model (SPEC §4.1)."""

    route: RouteConfig = field(default_factory=RouteConfig)
    """The earlier traversal: ``before_m`` (20 m), L ~ U[``travel_min_m``, ``travel_max_m``] (30–150 m)."""
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    """The odometry error model (α1…α4 and the heading bias) that bends the prior and sets K."""
    lidar: LidarConfig = field(default_factory=LidarConfig)
    """The mapping lidar: ``lidar_range_m`` 10 m, 0.5° beams."""
    scan_every_m: float = 0.5
    """[ours] Distance between the route's scans: a front-end integrates a scan per half metre or
    so of travel (the route's poses lie 0.25 m apart)."""
    scan_map: ScanMapConfig = field(default_factory=ScanMapConfig)
    """Log-odds of a hit and a miss, their clamps and the thresholds of the trinary prior."""
    log_scan_map: ScanMapConfig = field(default_factory=lambda: LOG_SCAN_MAP)
    """How a log workspace's real scans make its prior (SPEC §4.3): as they made its true map
    (:data:`~alcon.world.log_workspace.LOG_SCAN_MAP`: beams used to 10 m, no-return beams skipped)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scan_every_m) and self.scan_every_m > 0):
            raise AlconError(f"scan-every must be a finite distance > 0 m, got {self.scan_every_m}")


@dataclass(frozen=True)
class Traversal:
    """A drawn earlier traversal: what the mapped prior of one episode is made from."""

    true_poses: Poses
    """The route's true poses, in travel order; the last is the episode's start."""
    estimated_poses: Poses
    """The odometry estimate of the same poses, anchored at the true start pose."""
    pvp_indices: tuple[int, ...]
    """Index of each candidate's PVP pose, in candidate order."""
    k_m: tuple[float, ...]
    """Each candidate's K: the 95% radius of its estimated PVP's covariance."""
    travel_m: float
    """L: the length of the route from the first candidate's PVP to the start."""
    config: MappedPriorConfig
    """The model it was drawn with (its lidar and log-odds make the grid)."""
    log_indices: tuple[int, ...] | None = None
    """On a log workspace, the log's index of each of ``true_poses``: the scans the prior
    integrates (:func:`draw_log_traversal`); None where the lidar is cast (a plain workspace)."""

    @property
    def predictions_xy(self) -> tuple[tuple[float, float], ...]:
        """Each candidate's predicted PVP: the estimated pose at its PVP."""
        return tuple((self.estimated_poses[i][0], self.estimated_poses[i][1]) for i in self.pvp_indices)


def _traversable_near(graph: GridGraph, cell: NDArray[np.int64]) -> NDArray[np.int64]:
    """``cell`` if ``graph`` may traverse it, else the nearest cell it may (a true PVP may fall on
    a planning cell the resampled mask leaves out)."""
    if graph.mask[cell[0], cell[1]]:
        return cell
    cells = np.argwhere(graph.mask)
    out: NDArray[np.int64] = cells[int(np.argmin(((cells - cell) ** 2).sum(axis=1)))]
    return out


def draw_traversal(
    graph: GridGraph, frame: GridFrame, pvp_cells: NDArray[np.int64], targets_xy: NDArray[np.float64],
    start_cell: NDArray[np.int64], config: MappedPriorConfig, rng: np.random.Generator,
) -> Traversal:
    """The earlier traversal through ``graph`` (planning cells of ``frame``) and its estimate.

    With several candidates the route visits the last candidate's PVP first (after ``before_m``),
    then each earlier one by a shortest route, and travels L from the first candidate's PVP to the
    start, so every candidate is a pose of the route.
    """
    pvps = [_traversable_near(graph, np.asarray(c, dtype=np.int64)) for c in pvp_cells]
    start = np.asarray(start_cell, dtype=np.int64)
    last = len(pvps) - 1
    main = sample_route(graph, frame, pvps[0], targets_xy[0], start, replace(config.route, before_m=0.0) if last else config.route, rng)
    # In travel order: the leg from the last candidate's PVP (after before_m) to the one before it,
    # ..., the leg to the first candidate's PVP, then the main route from there to the start.
    legs = [main]
    for k in range(1, last + 1):
        shortest = replace(config.route, before_m=config.route.before_m if k == last else 0.0, travel_min_m=0.0, travel_max_m=0.0)
        legs.insert(0, sample_route(graph, frame, pvps[k], targets_xy[k], pvps[k - 1], shortest, rng))
    parts, pvp_at, first = [], [], 0
    for n, leg in enumerate(legs):
        keep = leg.world_poses if n == len(legs) - 1 else leg.world_poses[:-1]  # a leg ends where the next begins
        parts.append(keep)
        pvp_at.append(first + leg.pvp_index)
        first += len(keep)
    poses = np.concatenate(parts)
    pvp_indices = tuple(pvp_at[::-1])  # candidate order: the main route's PVP is candidate 0's
    estimate = sample_estimate(poses, config.odometry, rng)
    k_m = tuple(radius95_m(pvp_covariance(poses, i, config.odometry)) for i in pvp_indices)
    return Traversal(_as_poses(poses), _as_poses(estimate.world_poses), pvp_indices, k_m, main.travel_m, config)


def draw_log_traversal(
    trajectory: Trajectory, pvp_indices: Sequence[int], start_index: int, config: MappedPriorConfig, rng: np.random.Generator,
) -> Traversal:
    """The earlier traversal on a log workspace (SPEC §4.3) and its estimate: the logged poses from
    ``before_m`` before the earliest PVP (or the log's first pose) to the start, ``pvp_indices``
    (log indices, in candidate order) all before ``start_index``.

    The odometry model's α's are per step of ``route.step_m`` (:mod:`alcon.sim.odometry`), while a
    log holds a pose per scan (about 1 m apart in the dev logs, 0.1 m in one): the estimate is
    drawn on the logged poses with every longer step split evenly into steps of at most
    ``step_m`` (position and heading interpolated), and read back at the logged poses.
    """
    poses = np.asarray(trajectory.pose_xytheta, dtype=np.float64)
    n = len(poses)
    if not 0 <= start_index < n or not pvp_indices or any(not 0 <= i < start_index for i in pvp_indices):
        raise ValueError(f"PVP indices {tuple(pvp_indices)} must lie before the start index {start_index} of {n} poses")
    along_m = trajectory.cumulative_m()
    earliest = min(pvp_indices)
    # the last pose at least before_m before the earliest PVP
    first = min(max(int(np.searchsorted(along_m, along_m[earliest] - config.route.before_m, side="right")) - 1, 0), earliest)
    route = poses[first : start_index + 1]
    dense, at = _split_steps(route, config.route.step_m)
    estimate = sample_estimate(dense, config.odometry, rng).world_poses[at]
    pvps = tuple(int(i) - first for i in pvp_indices)
    k_m = tuple(radius95_m(pvp_covariance(dense, int(at[i]), config.odometry)) for i in pvps)
    travel_m = float(along_m[start_index] - along_m[pvp_indices[0]])
    return Traversal(_as_poses(route), _as_poses(estimate), pvps, k_m, travel_m, config, tuple(range(first, start_index + 1)))


def _split_steps(poses: NDArray[np.float64], step_m: float) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """``poses`` with each step longer than ``step_m`` split evenly, and the index of each pose
    of ``poses`` among them."""
    d = np.diff(poses, axis=0)
    d[:, 2] = wrap_rad(d[:, 2])  # the shorter way round
    parts = np.maximum(np.ceil(np.hypot(d[:, 0], d[:, 1]) / step_m - 1e-9), 1).astype(np.int64)
    at = np.concatenate([[0], np.cumsum(parts)])
    which = np.repeat(np.arange(len(parts)), parts)
    frac = (np.arange(int(at[-1])) - at[which]) / parts[which]
    dense = np.concatenate([poses[which] + frac[:, None] * d[which], poses[-1:]])
    dense[:, 2] = wrap_rad(dense[:, 2])
    return dense, at


def _as_poses(poses: NDArray[np.float64]) -> Poses:
    return tuple((float(x), float(y), float(t)) for x, y, t in poses)


HIT_DEPTH_CELLS: float = 1e-4
"""[ours] How far (cells) a simulated hit is carried into the opaque cell its beam entered, so that
the integrator credits that cell: far above rounding (1e-13 cells), far below a cell."""

GRID_CACHE_BYTES: int = 64 * 2**20
"""Bytes of mapped prior grids a process keeps (:data:`GRIDS`), least recently used dropped first."""
GRIDS: ByteLru[tuple[Traversal, GridFrame], Grid] = ByteLru(GRID_CACHE_BYTES, lambda grid: int(grid.cells.nbytes))
"""The process's mapped prior grids by traversal and frame: an episode's planners share one (a
traversal belongs to one workspace; a log's names its scans by index)."""


def mapped_grid(traversal: Traversal, opaque: NDArray[np.bool_], frame: GridFrame, trajectory: Trajectory | None = None) -> Grid:
    """The prior of a traversal on ``frame``, from :data:`GRIDS` or made: one scan per
    ``scan_every_m`` of the true poses, integrated at the estimated poses. On a log workspace the
    scans are the log's own (``trajectory``, the workspace's, with its scans; ``log_scan_map``),
    elsewhere the lidar is cast on the prior-time opacity ``opaque`` (as it is on a log workspace
    that keeps no scans)."""
    if traversal.log_indices is not None and trajectory is None:
        raise ValueError("a log traversal's prior needs the log's trajectory")
    return GRIDS.get_or_make((traversal, frame), lambda: _make_grid(traversal, opaque, frame, trajectory))


def _make_grid(traversal: Traversal, opaque: NDArray[np.bool_], frame: GridFrame, trajectory: Trajectory | None) -> Grid:
    config = traversal.config
    true = np.asarray(traversal.true_poses, dtype=np.float64)
    estimated = np.asarray(traversal.estimated_poses, dtype=np.float64)
    along_m = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(true[:, :2], axis=0).T))])
    # A scan where the route has come another scan_every_m, and always at the start pose.
    keep = np.flatnonzero(np.diff(np.floor(along_m / config.scan_every_m), prepend=-1.0) > 0)
    keep = np.union1d(keep, [len(true) - 1])
    if traversal.log_indices is not None and trajectory is not None and trajectory.ranges_m is not None:
        assert trajectory.beam_angles_rad is not None and trajectory.max_range_m is not None
        scan_map = config.log_scan_map
        ranges: NDArray[np.floating] = trajectory.ranges_m[np.asarray(traversal.log_indices)[keep]]
        angles, max_range_m = trajectory.beam_angles_rad, trajectory.max_range_m
    else:
        scan_map = config.scan_map
        scans = config.lidar.on_grid(opaque, frame).scan(true[keep])  # a beam that hit nothing reads the range
        # The lidar measures to the edge where a beam enters an opaque cell, and the integrator
        # credits the cell holding a beam's end: on the edge, rounding picks the free cell before it
        # on about half the sides, a wall a cell thick into free space even at the true pose.
        ranges = np.where(scans.hit, scans.range_m + HIT_DEPTH_CELLS * frame.resolution_m, scans.range_m)
        angles, max_range_m = config.lidar.beam_angles_rad(), config.lidar.range_m
    log_odds = integrate_scans(frame, estimated[keep], ranges, angles, max_range_m, scan_map)
    return occupancy_grid(log_odds, frame, scan_map)
