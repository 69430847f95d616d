"""LD-ALC episodes: target, PVP, start, K and the drifted prior (SPEC §4).

An episode is fully determined by its :class:`EpisodeSpec`, which is sampled from a scene and a
``numpy.random.Generator``; every planner runs the same spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from alcon.errors import AlconError
from alcon.sim.mapped_prior import MappedPriorConfig, Traversal, draw_log_traversal, draw_traversal, mapped_grid
from alcon.sim.odometry import wrap_rad
from alcon.sim.prior import Drift, Prior
from alcon.sim.scene import Scene
from alcon.world.change import ChangeConfig, ChangeRecord

SIM_STREAM: int = 1
"""Third key of an episode's simulator stream, ``default_rng([seed, episode, SIM_STREAM])``; the
episode itself is drawn from ``default_rng([seed, episode])``."""
PLANNER_STREAM: int = 2
"""Third key of an episode's planner stream. A new random draw of an episode gets a key of its own,
so that existing episodes keep their rows."""
PRIOR_STREAM: int = 3
"""Third key of the stream of a mapped prior's earlier route and odometry noise (SPEC §4.1)."""
CHANGE_STREAM: int = 4
"""Third key of the stream of the world's change since the prior (SPEC §4.2; :mod:`alcon.sim.changed`)."""

GOAL_REACH_MARGIN_M: float = 10.0
"""Margin of :attr:`EpisodeConfig.goal_reach_m` [ours]: true geodesics and the planning grid's paths differ a little."""

PriorModel = Literal["rigid", "mapped"]
PRIOR_MODELS: tuple[PriorModel, ...] = ("rigid", "mapped")
"""The drift models (SPEC §4.12)."""


@dataclass(frozen=True)
class EpisodeConfig:
    """The episode protocol; defaults from SPEC §4."""

    k_min_m: float = 0.5
    """Lower bound of K ~ U[k_min, k_max] (paper)."""
    k_max_m: float = 6.0
    """Upper bound of K (paper)."""
    min_start_distance_m: float = 4.0
    """Minimum geodesic distance from the start to the success region."""
    max_start_distance_m: float = 30.0
    """Maximum geodesic distance from the start to the success region."""
    prior_rotation_deg: float = 3.0
    """The prior map is rotated by U[-this, this] about the PVP."""
    prior_failure_rate: float = 0.0
    """Probability that a candidate's prior fails catastrophically (SPEC §4.7)."""
    n_targets: int = 1
    """Number of candidate PVPs; reaching any is success (SPEC §4.8)."""
    rf_decisions: int = 5
    """S: the first S decisions use RF for every method (paper)."""
    max_decisions: int = 60
    """Decision budget."""
    max_path_m: float = 150.0
    """Path budget (m)."""
    observe_every_m: float = 0.25
    """Distance between observations along a path (habitat's forward step)."""
    scan_views: int = 9
    """Views of the 360 degree scan at the start."""
    prior_model: PriorModel = "rigid"
    """The drift model (SPEC §4.12): ``rigid``, the truth moved as one block with K ~ U[k_min, k_max]
    (the paper table's protocol), or ``mapped``, the map a SLAM front-end built along a drifting
    earlier route, with K from its covariance (SPEC §4.1; the K range then only sets K_max of the
    ``linear`` w_ALC rule)."""
    mapped: MappedPriorConfig = field(default_factory=MappedPriorConfig)
    """The mapped model's route, odometry, lidar and log-odds (read only with ``prior_model="mapped"``)."""
    change: ChangeConfig = field(default_factory=ChangeConfig)
    """How the world changed since the prior (SPEC §4.2; rate 0 by default: the prior's world)."""

    def __post_init__(self) -> None:
        for name in ("k_min_m", "k_max_m"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise AlconError(f"{name.removesuffix('_m').replace('_', '-')} must be a finite K >= 0, got {value}")
        if self.k_min_m > self.k_max_m:
            raise AlconError(f"k-min ({self.k_min_m}) must not exceed k-max ({self.k_max_m})")
        if not 0.0 <= self.prior_failure_rate <= 1.0:
            raise AlconError(f"prior-failure-rate must be in [0, 1], got {self.prior_failure_rate}")
        if self.n_targets < 1:
            raise AlconError(f"targets must be >= 1, got {self.n_targets}")
        if self.prior_model not in PRIOR_MODELS:
            raise AlconError(f"prior must be one of {', '.join(PRIOR_MODELS)}, got {self.prior_model!r}")

    @property
    def budget(self) -> dict[str, float]:
        return {"decisions": self.max_decisions, "path_m": self.max_path_m}

    @property
    def goal_reach_m(self) -> float:
        """How far from the goal a robot of this protocol can get: the farthest start plus the path
        budget, with :data:`GOAL_REACH_MARGIN_M`; goal fields need reach no farther."""
        return self.max_start_distance_m + self.max_path_m + GOAL_REACH_MARGIN_M


@dataclass(frozen=True)
class TargetSpec:
    """One candidate PVP and its prediction."""

    object_id: int
    """The target object instance."""
    label: str
    """Its label (the ON goal)."""
    target_xy: tuple[float, float]
    """Centre of the target object (m)."""
    target_size_xy: tuple[float, float]
    """Size of the target object's box (m)."""
    pvp_cell: tuple[int, int]
    """The planning cell holding the true previously visited viewpoint."""
    pvp_xy: tuple[float, float]
    """The true PVP (m): the centre of a success-region cell of the true map (on a log workspace under
    the mapped prior, the logged pose there)."""
    k_m: float
    """Prior uncertainty radius."""
    pred_xy: tuple[float, float]
    """Predicted PVP from the prior map (m)."""
    rotation_rad: float
    """Rotation of this candidate's prior about its PVP."""
    prior_failed: bool
    """Whether the prediction came from a catastrophic prior failure."""


@dataclass(frozen=True)
class EpisodeSpec:
    """Everything needed to replay an episode."""

    episode: int
    """Episode index within the benchmark."""
    seed: int
    """Seed of the episode's RNG streams."""
    workspace: str
    """Workspace name (map YAML path or ``procedural:<seed>``)."""
    start_cell: tuple[int, int]
    """Start cell (planning grid)."""
    start_xy: tuple[float, float]
    """Start position (m): the start cell's centre."""
    start_yaw: float
    """Start heading (rad)."""
    targets: tuple[TargetSpec, ...]
    """Candidate PVPs."""
    shortest_m: float
    """l: geodesic distance on the true map from its cell holding ``start_xy`` to the nearest success region."""
    traversal: Traversal | None = None
    """The mapped prior's earlier traversal (SPEC §4.1); None for the rigid model."""
    change: ChangeRecord | None = None
    """What changed since the prior (SPEC §4.2), the world the robot runs in being the changed one
    (:func:`alcon.sim.changed.changed_scene`); None for an unchanged world (change rate 0)."""

    @property
    def prior_model(self) -> PriorModel:
        return "rigid" if self.traversal is None else "mapped"

    @property
    def pvp_error_m(self) -> float:
        """|predicted − true PVP| of the first candidate (m)."""
        t0 = self.targets[0]
        return math.hypot(t0.pred_xy[0] - t0.pvp_xy[0], t0.pred_xy[1] - t0.pvp_xy[1])

    @property
    def object_ids(self) -> list[int]:
        return [t.object_id for t in self.targets]

    def sim_rng(self) -> np.random.Generator:
        """The simulator's stream of this episode (detection noise): ``[seed, episode, 1]``."""
        return np.random.default_rng([self.seed, self.episode, SIM_STREAM])

    def planner_rng(self) -> np.random.Generator:
        """The planner's stream of this episode (phase 1's random frontiers, then the planner's own
        draws): ``[seed, episode, 2]``."""
        return np.random.default_rng([self.seed, self.episode, PLANNER_STREAM])

    def prior(self, scene: Scene) -> Prior:
        """What the planner is told of the prior map, on ``scene`` (the scene the spec was sampled on)."""
        predictions, k_m = tuple(t.pred_xy for t in self.targets), tuple(t.k_m for t in self.targets)
        if self.traversal is not None:
            grid = partial(mapped_grid, self.traversal, scene.opaque, scene.grid.frame, scene.workspace.trajectory)
            return Prior(grid, predictions, k_m, k_error="gaussian", anchored=True)
        t0 = self.targets[0]
        drift = Drift(t0.pvp_xy, (t0.pred_xy[0] - t0.pvp_xy[0], t0.pred_xy[1] - t0.pvp_xy[1]), t0.rotation_rad)
        return Prior(partial(drift.moved_grid, scene.grid), predictions, k_m)


def _uniform_in_disk(rng: np.random.Generator, r_min: float, r_max: float) -> np.ndarray:
    """A point uniform (by area) in the annulus r_min <= r <= r_max."""
    r = math.sqrt(rng.uniform(r_min**2, r_max**2))
    a = rng.uniform(-math.pi, math.pi)
    return np.array([r * math.cos(a), r * math.sin(a)])


def _predict(
    scene: Scene, pvp_xy: np.ndarray, pvp_cell: np.ndarray, k_m: float, failed: bool, rng: np.random.Generator
) -> np.ndarray:
    """Predicted PVP: within K normally; at 2-4 K or from another room on a failure (SPEC §4.7).

    ``pvp_cell`` is the planning cell holding the true PVP ``pvp_xy``; another room's prediction
    is a traversable planning cell of that room.
    """
    frame = scene.grid.frame
    pred_xy: np.ndarray
    if not failed:
        pred_xy = np.asarray(pvp_xy + _uniform_in_disk(rng, 0.0, k_m), dtype=np.float64)
        return pred_xy
    ws = scene.workspace
    if ws.room_ids is not None and rng.random() < 0.5:
        own = ws.room_ids[pvp_cell[0], pvp_cell[1]]
        other = scene.traversable & (ws.room_ids > 0) & (ws.room_ids != own)
        cells = np.argwhere(other)
        if len(cells):
            pred_xy = np.asarray(frame.cell_to_world(cells[rng.integers(len(cells))]), dtype=np.float64)
            return pred_xy
    pred_xy = np.asarray(pvp_xy + _uniform_in_disk(rng, 2.0 * max(k_m, 0.5), 4.0 * max(k_m, 0.5)), dtype=np.float64)
    return pred_xy


def sample_episode(
    scene: Scene, config: EpisodeConfig, rng: np.random.Generator, episode: int = 0, seed: int = 0
) -> EpisodeSpec | None:
    """Sample a solvable episode on ``scene``, or None when the scene has none (SPEC §4).

    Targets, their success regions, PVPs and l are ground truth, on the true map; the start is a
    traversable planning cell (where the robot stands) whose centre lies on a true cell at the
    allowed distance, and the spec's cells are planning cells (:class:`~alcon.sim.scene.Scene`).
    With a change rate above 0 the episode then moves into the changed world (SPEC §4.2;
    :func:`alcon.sim.changed.changed_episode`: its record, and l there).
    """
    ws = scene.workspace
    if config.prior_model == "mapped" and ws.trajectory is not None:
        return _changed(scene, _log_episode(scene, config, episode, seed), config)
    # Objects in random order; success regions are computed only until enough targets are found
    # (a furnished office floor holds hundreds of objects).
    object_ids: list[int] = []
    for oid in rng.permutation(len(ws.objects)):
        if len(scene.success_region(int(oid))) > 0:
            object_ids.append(int(oid))
            if len(object_ids) == config.n_targets:
                break
    if len(object_ids) < config.n_targets:
        return None
    goals = scene.goal_field(object_ids, config.goal_reach_m)
    plan_cells = np.argwhere(scene.traversable)
    truth_cells = scene.truth_cell(plan_cells)
    d = goals.at(truth_cells)
    starts = plan_cells[(d >= config.min_start_distance_m) & (d <= config.max_start_distance_m)]
    if len(starts) == 0:
        return None
    start = starts[rng.integers(len(starts))]
    frame = scene.grid.frame
    truth_frame = scene.truth.grid.frame
    targets = []
    for oid in object_ids:
        region = scene.success_region(oid)
        pvp = region[rng.integers(len(region))]
        k_m = float(rng.uniform(config.k_min_m, config.k_max_m))
        failed = bool(rng.random() < config.prior_failure_rate)
        pvp_xy = truth_frame.cell_to_world(pvp)
        pvp_cell = frame.world_to_cell(pvp_xy)
        pred = _predict(scene, pvp_xy, pvp_cell, k_m, failed, rng)
        rotation = math.radians(float(rng.uniform(-config.prior_rotation_deg, config.prior_rotation_deg)))
        obj = ws.objects[oid]
        targets.append(
            TargetSpec(
                oid, obj.label, obj.center_xy, obj.size_xy, (int(pvp_cell[0]), int(pvp_cell[1])), (float(pvp_xy[0]), float(pvp_xy[1])),
                k_m, (float(pred[0]), float(pred[1])), rotation, failed,
            )
        )
    start_xy = frame.cell_to_world(start)
    spec = EpisodeSpec(
        episode, seed, ws.name, (int(start[0]), int(start[1])), (float(start_xy[0]), float(start_xy[1])),
        float(rng.uniform(-math.pi, math.pi)), tuple(targets), float(goals.at(scene.truth_cell(start))),
    )
    return _changed(scene, spec if config.prior_model == "rigid" else _mapped(scene, spec, config), config)


def _changed(scene: Scene, spec: EpisodeSpec | None, config: EpisodeConfig) -> EpisodeSpec | None:
    """``spec`` in the changed world when the change rate is above 0 (SPEC §4.2), else itself."""
    if spec is None or config.change.rate == 0.0:
        return spec
    from alcon.sim.changed import changed_episode  # it builds on this module

    return changed_episode(scene, spec, config)


def _mapped(scene: Scene, spec: EpisodeSpec, config: EpisodeConfig) -> EpisodeSpec:
    """``spec`` with a mapped prior: the rigid draws stay as they were (so both models run the same
    targets and starts), and the traversal, drawn from the episode's prior stream, tells each
    candidate's prediction and K; a catastrophic failure keeps its failed prediction (SPEC §4.7)."""
    rng = np.random.default_rng([spec.seed, spec.episode, PRIOR_STREAM])
    traversal = draw_traversal(
        scene.graph, scene.grid.frame, np.array([t.pvp_cell for t in spec.targets]), np.array([t.target_xy for t in spec.targets]),
        np.array(spec.start_cell), config.mapped, rng,
    )
    targets = tuple(
        replace(t, k_m=k, rotation_rad=0.0, pred_xy=t.pred_xy if t.prior_failed else pred)
        for t, k, pred in zip(spec.targets, traversal.k_m, traversal.predictions_xy, strict=True)
    )
    return replace(spec, targets=targets, traversal=traversal)


def _log_episode(scene: Scene, config: EpisodeConfig, episode: int, seed: int) -> EpisodeSpec | None:
    """A mapped episode on a log workspace (SPEC §4.1, §4.3), or None when the log holds none.

    The PVPs and the start are poses of the log: the start a pose on a traversable cell whose
    geodesic distance to the success region is within the start distances, candidate 0's PVP a
    pose before it in that target's success region, the travel between them as near a drawn L ~
    U[``travel_min_m``, ``travel_max_m``] as the log allows (within the range where it can), every
    further candidate's PVP a pose before candidate 0's. Targets are tried in random order among
    the objects within the recognition radius of the route. The start faces as the log does.
    Everything is drawn from the episode's prior stream, so no other episode changes; success and
    l are judged on the true map (the log's scans at its corrected poses) as on any workspace.
    """
    ws = scene.workspace
    assert ws.trajectory is not None
    rng = np.random.default_rng([seed, episode, PRIOR_STREAM])
    route = config.mapped.route
    poses = ws.trajectory.pose_xytheta
    along_m = ws.trajectory.cumulative_m()
    frame, truth_frame = scene.grid.frame, scene.truth.grid.frame
    cells = frame.world_to_cell(poses[:, :2])
    standable = frame.contains(cells)
    standable[standable] = scene.traversable[cells[standable, 0], cells[standable, 1]]
    truth_cells = truth_frame.world_to_cell(poses[:, :2])
    truth_flat = np.full(len(poses), -1, dtype=np.int64)  # -1: off the true map
    on_truth = truth_frame.contains(truth_cells)
    truth_flat[on_truth] = np.ravel_multi_index(tuple(truth_cells[on_truth].T), truth_frame.shape)
    at_start = scene.truth_cell(np.where(standable[:, None], cells, 0))  # the true cell l is read at

    def seen_from(oid: int) -> NDArray[np.bool_]:
        """Poses on a traversable cell of the object's success region."""
        region = np.ravel_multi_index(tuple(scene.success_region(oid).T), truth_frame.shape)
        inside: NDArray[np.bool_] = standable & np.isin(truth_flat, region)
        return inside

    travel_m = float(rng.uniform(route.travel_min_m, route.travel_max_m))
    radius_m = scene.robot.recognition_radius_m
    near = np.array([o.id for o in ws.objects if float(o.distance_m(poses[:, :2]).min()) <= radius_m], dtype=np.int64)
    order = [int(oid) for oid in rng.permutation(near)]

    def candidates(within_range: bool) -> tuple[list[tuple[int, int]], int] | None:
        """(object, PVP pose index) of each candidate, candidate 0 first, and the start pose index."""
        for oid in order:
            pvp_ok = seen_from(oid)
            if not pvp_ok.any():
                continue
            d = scene.goal_field([oid], config.goal_reach_m).at(at_start)
            start_ok = standable & (d >= config.min_start_distance_m) & (d <= config.max_start_distance_m)
            pair = _log_pair(along_m, pvp_ok, start_ok, travel_m, route.travel_min_m, route.travel_max_m, within_range, rng)
            if pair is None:
                continue
            chosen, start = [(oid, pair[0])], pair[1]
            # Further candidates: seen from a pose before candidate 0's PVP, no nearer the start than allowed
            for other in order:
                if len(chosen) == config.n_targets:
                    break
                if other == oid:
                    continue
                before = seen_from(other)
                before[pair[0] :] = False
                if before.any() and scene.goal_field([other], config.goal_reach_m).at(at_start[start]) >= config.min_start_distance_m:
                    ids = np.flatnonzero(before)
                    chosen.append((other, int(ids[rng.integers(len(ids))])))
            if len(chosen) == config.n_targets:
                return chosen, start
        return None

    # A travel within the range where the log has one for some target, else as near it as the log allows
    found = candidates(True) or candidates(False)
    if found is None:
        return None
    chosen, start = found
    traversal = draw_log_traversal(ws.trajectory, [i for _, i in chosen], start, config.mapped, rng)
    targets = []
    for (oid, i), k_m, pred in zip(chosen, traversal.k_m, traversal.predictions_xy, strict=True):
        pvp_xy = poses[i, :2]
        failed = bool(rng.random() < config.prior_failure_rate)
        told = _predict(scene, pvp_xy, cells[i], k_m, True, rng) if failed else np.asarray(pred)
        obj = ws.objects[oid]
        targets.append(TargetSpec(oid, obj.label, obj.center_xy, obj.size_xy, (int(cells[i, 0]), int(cells[i, 1])),
                                  (float(pvp_xy[0]), float(pvp_xy[1])), k_m, (float(told[0]), float(told[1])), 0.0, failed))
    shortest_m = float(scene.goal_field([oid for oid, _ in chosen], config.goal_reach_m).at(at_start[start]))
    start_xy = frame.cell_to_world(cells[start])
    return EpisodeSpec(
        episode, seed, ws.name, (int(cells[start, 0]), int(cells[start, 1])), (float(start_xy[0]), float(start_xy[1])),
        float(wrap_rad(poses[start, 2])), tuple(targets), shortest_m, traversal,
    )


def _log_pair(
    along_m: NDArray[np.float64], pvp_ok: NDArray[np.bool_], start_ok: NDArray[np.bool_], travel_m: float,
    travel_min_m: float, travel_max_m: float, within_range: bool, rng: np.random.Generator,
) -> tuple[int, int] | None:
    """A PVP pose and a later start pose (log indices, ``along_m`` the distance along the log to
    each), or None: the PVP uniform among those with a start after them within the travel range
    (``within_range``) or at any travel, then the start among those whose travel from it is nearest
    ``travel_m``."""
    n = len(along_m)
    lo, hi = np.arange(1, n + 1), np.full(n, n)  # the starts after pose i are the poses [lo, hi)
    if within_range:  # a window, the distance along the log being nondecreasing
        lo = np.maximum(np.searchsorted(along_m, along_m + travel_min_m, side="left"), lo)
        hi = np.searchsorted(along_m, along_m + travel_max_m, side="right")
    count = np.concatenate([[0], np.cumsum(start_ok)])
    pick = np.flatnonzero(pvp_ok & (hi > lo) & (count[np.maximum(hi, lo)] > count[lo]))
    if len(pick) == 0:
        return None
    i = int(pick[rng.integers(len(pick))])
    window = slice(int(lo[i]), int(hi[i]))
    starts = np.flatnonzero(start_ok[window]) + window.start
    j = int(starts[np.argmin(np.abs(along_m[starts] - along_m[i] - travel_m))])
    return i, j
