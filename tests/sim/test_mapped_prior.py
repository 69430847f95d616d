"""The mapped prior (SPEC §4.1): the map a SLAM front-end builds along a drifting earlier route.

Plain workspaces here are hand-made corridors of 0.1 m cells (the planning grid is the true
grid): the conftest's corridor (12 x 100 cells, one-cell walls, a refrigerator in rows 4..7,
cols 95..98) and a longer one with an object at each end. A 360° scan of 10 m from anywhere in
such a corridor sees every free cell and both long walls, so the map a noise-free route makes
can be written down: its known cells are the truth.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, sample_episode
from alcon.sim.mapped_prior import GRIDS, MappedPriorConfig, Traversal, draw_log_traversal, mapped_grid
from alcon.sim.odometry import OdometryConfig, pvp_covariance, radius95_m, wrap_rad
from alcon.sim.route import RouteConfig
from alcon.sim.scene import Scene
from alcon.world.grid import FREE, OCCUPIED, Grid
from alcon.world.log_workspace import LOG_SCAN_MAP
from alcon.world.scan_map import scan_grid
from alcon.world.trajectory import Trajectory
from alcon.world.workspace import Workspace, WorldObject

NO_NOISE = OdometryConfig(alpha1=0.0, alpha2=0.0, alpha3=0.0, alpha4=0.0, heading_bias_sd_rad_per_m=0.0)
SHORT_ROUTE = RouteConfig(before_m=3.0, travel_min_m=12.0, travel_max_m=12.0)
"""A route the size of the corridor: 3 m before the PVP and L = 12 m after it."""


def plain_config(odometry: OdometryConfig | None = None, n_targets: int = 1) -> EpisodeConfig:
    """The mapped model on :data:`SHORT_ROUTE`, with ``odometry`` (default: the defaults)."""
    return EpisodeConfig(prior_model="mapped", n_targets=n_targets,
                         mapped=MappedPriorConfig(route=SHORT_ROUTE, odometry=odometry or OdometryConfig()))


@pytest.fixture(scope="module")
def corridor_scene(corridor: Callable[..., Workspace]) -> Scene:
    return Scene(corridor())


def plain_mapped(scene: Scene, config: EpisodeConfig, seed: int) -> tuple[EpisodeSpec, Traversal]:
    spec = sample_episode(scene, config, np.random.default_rng(seed), episode=seed, seed=5)
    assert spec is not None and spec.traversal is not None
    return spec, spec.traversal


def assert_known_cells_are_the_truth(prior: Grid, scene: Scene) -> None:
    """The corridor's map as scans at the true poses see it: every free cell FREE (a 10 m scan
    reaches them all), and every OCCUPIED cell opaque in the truth."""
    free = ~scene.opaque
    assert (prior.cells[free] == FREE).all()
    assert scene.opaque[prior.cells == OCCUPIED].all()


def test_plain_mapped_prior_is_exact_at_the_start_pose(corridor_scene: Scene) -> None:
    # A heading bias of 3°/m: the far end of the 15 m route is estimated metres off.
    bent = replace(NO_NOISE, heading_bias_sd_rad_per_m=0.05)
    spec, tv = plain_mapped(corridor_scene, plain_config(bent), seed=2)
    true, est = np.array(tv.true_poses), np.array(tv.estimated_poses)
    assert tuple(true[-1, :2]) == spec.start_xy
    assert tv.estimated_poses[-1] == tv.true_poses[-1]
    assert math.hypot(*(est[0, :2] - true[0, :2])) > 0.5
    # The scan from the start pose alone, as the prior integrates it: the truth wherever it reaches.
    start_only = replace(tv, true_poses=tv.true_poses[-1:], estimated_poses=tv.estimated_poses[-1:], pvp_indices=(0,))
    prior = mapped_grid(start_only, corridor_scene.opaque, corridor_scene.grid.frame)
    assert_known_cells_are_the_truth(prior, corridor_scene)
    r, c = spec.start_cell
    near = prior.cells[:, c - 10 : c + 11]  # within 1 m along the corridor: its full width
    assert (near[0] == OCCUPIED).all() and (near[-1] == OCCUPIED).all() and (near[1:-1] == FREE).all()


@pytest.mark.parametrize("seed", [0, 3])
def test_plain_mapped_prior_without_odometry_noise_is_the_scans_at_the_true_poses(corridor_scene: Scene, seed: int) -> None:
    spec, tv = plain_mapped(corridor_scene, plain_config(NO_NOISE), seed)
    assert np.allclose(tv.estimated_poses, tv.true_poses, rtol=0.0, atol=1e-9)
    assert tv.k_m == (0.0,) and spec.targets[0].k_m == 0.0
    assert spec.pvp_error_m < 1e-9
    frame = corridor_scene.grid.frame
    prior = mapped_grid(tv, corridor_scene.opaque, frame)
    at_truth = mapped_grid(replace(tv, estimated_poses=tv.true_poses), corridor_scene.opaque, frame)
    assert np.array_equal(prior.cells, at_truth.cells)
    assert_known_cells_are_the_truth(prior, corridor_scene)
    # Scans every half metre along the corridor hit each cell of both long walls.
    assert (prior.cells[0, 1:-1] == OCCUPIED).all() and (prior.cells[-1, 1:-1] == OCCUPIED).all()


def two_object_corridor() -> Workspace:
    """12 x 160 cells of 0.1 m with one-cell walls: a sofa in rows 4..7, cols 1..4 (x 0.1..0.5 m)
    and a refrigerator in rows 4..7, cols 155..158 (x 15.5..15.9 m)."""
    cells = np.full((12, 160), FREE, dtype=np.uint8)
    cells[0, :] = cells[-1, :] = OCCUPIED
    cells[:, 0] = cells[:, -1] = OCCUPIED
    cells[4:8, 1:5] = OCCUPIED
    cells[4:8, 155:159] = OCCUPIED
    objects = (WorldObject(0, "sofa", (0.3, 0.6), (0.4, 0.4)), WorldObject(1, "refrigerator", (15.7, 0.6), (0.4, 0.4)))
    return Workspace("two objects", Grid.from_cells(cells), (), None, objects)


@pytest.mark.parametrize("seed", [1, 4])
def test_plain_multi_pvp_candidates_are_route_poses_with_their_own_k(seed: int) -> None:
    scene = Scene(two_object_corridor())
    odometry = OdometryConfig()
    spec, tv = plain_mapped(scene, plain_config(odometry, n_targets=2), seed)
    assert len(spec.targets) == 2 and len(tv.pvp_indices) == 2
    true = np.array(tv.true_poses)
    for t, i, k in zip(spec.targets, tv.pvp_indices, tv.k_m, strict=True):
        x, y, yaw = tv.true_poses[i]
        assert (x, y) == pytest.approx(t.pvp_xy, abs=1e-9)
        assert yaw == pytest.approx(math.atan2(t.target_xy[1] - y, t.target_xy[0] - x), abs=1e-12)
        assert t.pred_xy == tv.estimated_poses[i][:2]
        assert t.k_m == k == radius95_m(pvp_covariance(true, i, odometry))
    # The route visits candidate 1 first, then candidate 0, then travels L to the start.
    first, second = tv.pvp_indices[1], tv.pvp_indices[0]
    assert first < second
    assert tv.travel_m == pytest.approx(float(np.hypot(*np.diff(true[second:, :2], axis=0).T).sum()), abs=1e-9)
    # Each K is its own covariance's radius: the earlier PVP's covariance also holds the steps
    # between the two, so the two differ.
    assert tv.k_m[0] != tv.k_m[1]
    assert radius95_m(pvp_covariance(true, first, odometry)) != radius95_m(pvp_covariance(true, second, odometry))


SHARED_FIELDS = ("episode", "seed", "workspace", "start_cell", "start_xy", "start_yaw", "shortest_m")
SHARED_TARGET_FIELDS = ("object_id", "label", "target_xy", "target_size_xy", "pvp_cell", "pvp_xy", "prior_failed")


@pytest.mark.parametrize("seed", [0, 7])
def test_plain_rigid_is_the_default_and_mapped_shares_the_episode_draw(corridor_scene: Scene, seed: int) -> None:
    assert EpisodeConfig().prior_model == "rigid"
    draws = {}
    specs = {}
    for name, config in (("default", EpisodeConfig()), ("rigid", EpisodeConfig(prior_model="rigid")), ("mapped", plain_config())):
        rng = np.random.default_rng(seed)
        specs[name] = sample_episode(corridor_scene, config, rng, episode=seed, seed=5)
        draws[name] = rng.random()  # the episode stream's next draw: the mapped model took nothing from it
    default, rigid, mapped = specs["default"], specs["rigid"], specs["mapped"]
    assert default is not None and rigid is not None and mapped is not None
    assert default == rigid and default.traversal is None and default.prior_model == "rigid"
    assert draws["default"] == draws["rigid"] == draws["mapped"]
    # The rigid draw: K from U[0.5, 6], the prediction within K, a rotation of at most 3°.
    t = default.targets[0]
    assert 0.5 <= t.k_m <= 6.0
    assert math.dist(t.pred_xy, t.pvp_xy) <= t.k_m and abs(t.rotation_rad) <= math.radians(3.0)
    assert mapped.prior_model == "mapped"
    for name in SHARED_FIELDS:
        assert getattr(mapped, name) == getattr(default, name), name
    for a, b in zip(mapped.targets, default.targets, strict=True):
        for name in SHARED_TARGET_FIELDS:
            assert getattr(a, name) == getattr(b, name), name
    # The mapped model tells its own prediction and K: the route's estimate, no rotation.
    assert mapped.traversal is not None
    m = mapped.targets[0]
    assert m.k_m == mapped.traversal.k_m[0] and m.pred_xy == mapped.traversal.predictions_xy[0] and m.rotation_rad == 0.0


# ---------------------------------------------------------------- log workspaces (SPEC §4.3)
# Log workspaces (the ``test_log_*`` functions) are made by hand in memory: a 12 x 4 m room of
# 0.1 m cells, a one-cell wall all round (interior x in [0.1, 12.1), y in [0.1, 4.1) m), and a
# logged route along y = 2.05 m: forward from x = 1.05 to 10.05 m facing +x (log poses 0..18, 0.5 m
# apart), then back to x = 1.05 m facing -x (pose 19 + m at x = 9.55 - 0.5 m, up to pose 36). Each
# pose holds a 360-beam scan of the bare walls, measured to the walls' cell centres (x = 0.05,
# 12.15 m, y = 0.05, 4.15 m), so that no range ends on a cell edge.
#
# A refrigerator fills x 11.5..11.9 m, y 1.8..2.2 m. Its success region on the route's row (row
# 20) starts at column 99 (centre x = 9.95 m, 1.55 m from its west face; column 98 is 1.65 m
# away), so of all log poses only pose 18 (x = 10.05 m, column 100) sees it, and the geodesic
# distance from column c of row 20 to the region is (99 - c) * 0.1 m. A wash basin against the
# bottom wall (x 6.0..6.4 m, y 0.1..0.3 m) lies 1.75 m from the route: no log pose sees it.
LOG_NO_ODOMETRY_ERROR = OdometryConfig(alpha1=0.0, alpha2=0.0, alpha3=0.0, alpha4=0.0, heading_bias_sd_rad_per_m=0.0)
LOG_POSES = np.column_stack([
    np.concatenate([1.05 + 0.5 * np.arange(19), 9.55 - 0.5 * np.arange(18)]), np.full(37, 2.05),
    np.where(np.arange(37) <= 18, 0.0, math.pi),
])
LOG_BEAMS_RAD = np.radians(np.arange(360.0))
LOG_MAX_RANGE_M = 80.0
LOG_PVP_INDEX = 18
"""The one log pose that sees the refrigerator."""


def _log_scan(x: float, y: float, theta: float) -> np.ndarray:
    a = theta + LOG_BEAMS_RAD
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 1e-12, (12.15 - x) / c, np.where(c < -1e-12, (0.05 - x) / c, np.inf))
        ty = np.where(s > 1e-12, (4.15 - y) / s, np.where(s < -1e-12, (0.05 - y) / s, np.inf))
    return np.minimum(tx, ty).astype(np.float32)


def _log_trajectory(with_scans: bool = True) -> Trajectory:
    if not with_scans:
        return Trajectory(LOG_POSES.copy(), LOG_POSES.copy(), np.arange(37.0))
    ranges = np.stack([_log_scan(*p) for p in LOG_POSES])
    return Trajectory(LOG_POSES.copy(), LOG_POSES.copy(), np.arange(37.0), ranges, LOG_BEAMS_RAD.copy(), LOG_MAX_RANGE_M)


def _log_workspace() -> Workspace:
    cells = np.full((42, 122), FREE, dtype=np.uint8)
    cells[[0, -1], :] = OCCUPIED
    cells[:, [0, -1]] = OCCUPIED
    cells[18:22, 115:119] = OCCUPIED  # the refrigerator
    cells[1:3, 60:64] = OCCUPIED  # the wash basin
    objects = (WorldObject(0, "refrigerator", (11.7, 2.0), (0.4, 0.4)), WorldObject(1, "wash basin", (6.2, 0.2), (0.4, 0.2)))
    return Workspace("room-corrected.yaml", Grid.from_cells(cells, 0.1), objects=objects, trajectory=_log_trajectory())


def _log_config(odometry: OdometryConfig | None = None, **episode: float) -> EpisodeConfig:
    """Starts 3-6 m from the success region (x 3.95..6.95 m on the route), travel 4.2-5.2 m, 2.8 m
    before the PVP, a scan at every log pose."""
    route = RouteConfig(before_m=2.8, travel_min_m=4.2, travel_max_m=5.2)
    mapped = MappedPriorConfig(route=route, odometry=odometry or OdometryConfig(), scan_every_m=0.1)
    kw: dict[str, float] = {"min_start_distance_m": 3.0, "max_start_distance_m": 6.0, **episode}
    return EpisodeConfig(prior_model="mapped", mapped=mapped, **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def log_scene() -> Scene:
    return Scene(_log_workspace())


def _log_spec(scene: Scene, config: EpisodeConfig, episode: int) -> EpisodeSpec:
    spec = sample_episode(scene, config, np.random.default_rng(episode), episode=episode, seed=5)
    assert spec is not None and spec.traversal is not None
    return spec


def test_log_room_geometry(log_scene: Scene) -> None:
    region = log_scene.success_region(0)
    assert region[region[:, 0] == 20, 1].min() == 99
    assert len(log_scene.success_region(1)) > 0  # the basin is seen from near it, not from the route
    assert log_scene.goal_field([0]).distance_m[20, 55] == pytest.approx(4.4)
    assert log_scene.goal_field([0]).distance_m[20, 50] == pytest.approx(4.9)


def test_log_episode_pvp_and_start_are_log_poses_the_start_after_the_pvp(log_scene: Scene) -> None:
    starts = set()
    for episode in range(12):
        spec = _log_spec(log_scene, _log_config(), episode)
        tv = spec.traversal
        assert tv is not None and tv.log_indices is not None
        t0 = spec.targets[0]
        assert t0.object_id == 0 and t0.label == "refrigerator"  # the basin is seen from no log pose
        # Travel 4.5 m (start pose 27, x = 5.55 m, column 55) or 5.0 m (pose 28, x = 5.05 m, column
        # 50): 4.0 and 5.5 m fall outside 4.2-5.2 m. The route starts at pose 12, the last pose
        # 2.8 m or more before the PVP.
        start = tv.log_indices[-1]
        assert start in (27, 28)
        starts.add(start)
        assert tv.log_indices == tuple(range(12, start + 1))
        assert tv.pvp_indices == (LOG_PVP_INDEX - 12,)
        np.testing.assert_array_equal(np.array(tv.true_poses), LOG_POSES[12 : start + 1])
        assert tv.travel_m == pytest.approx(0.5 * (start - LOG_PVP_INDEX))
        assert t0.pvp_xy == (LOG_POSES[LOG_PVP_INDEX, 0], LOG_POSES[LOG_PVP_INDEX, 1]) and t0.pvp_cell == (20, 100)
        column = 55 if start == 27 else 50
        assert spec.start_cell == (20, column)
        assert spec.start_xy == pytest.approx((column * 0.1 + 0.05, 2.05))
        assert math.cos(spec.start_yaw) == pytest.approx(-1.0)  # facing -x, as the log does there
        assert spec.shortest_m == pytest.approx((99 - column) * 0.1)
        # The estimate is anchored at the start pose; the prediction is the estimate at the PVP.
        assert tv.estimated_poses[-1] == pytest.approx((LOG_POSES[start, 0], LOG_POSES[start, 1], -math.pi))
        assert t0.pred_xy == tv.estimated_poses[tv.pvp_indices[0]][:2]
        assert spec.pvp_error_m == pytest.approx(math.dist(t0.pred_xy, t0.pvp_xy))
        assert t0.k_m > 0 and t0.rotation_rad == 0.0 and not t0.prior_failed
    assert starts == {27, 28}


def test_log_episode_is_drawn_from_the_prior_stream_only(log_scene: Scene) -> None:
    config = _log_config()
    a = sample_episode(log_scene, config, np.random.default_rng(0), episode=3, seed=5)
    b = sample_episode(log_scene, config, np.random.default_rng(99), episode=3, seed=5)
    assert a is not None and a == b  # the episode's own stream is not read
    # Rigid episodes on a log workspace are those of the same map without its trajectory.
    plain = Scene(Workspace("room.yaml", log_scene.truth.grid, objects=log_scene.workspace.objects))
    rigid_config = EpisodeConfig(min_start_distance_m=3.0, max_start_distance_m=6.0)
    rigid = sample_episode(log_scene, rigid_config, np.random.default_rng(7), episode=3, seed=5)
    again = sample_episode(plain, rigid_config, np.random.default_rng(7), episode=3, seed=5)
    assert rigid is not None and again is not None and rigid.traversal is None
    assert rigid.targets == again.targets and rigid.start_cell == again.start_cell


def test_log_travel_is_as_near_the_range_as_the_log_allows(log_scene: Scene) -> None:
    # No start lies 20-30 m after the PVP: the start is the one whose travel is nearest, 6.0 m
    # (pose 30, x = 4.05 m, 5.9 m from the region; pose 31 is 6.4 m away).
    route = RouteConfig(before_m=2.8, travel_min_m=20.0, travel_max_m=30.0)
    config = EpisodeConfig(min_start_distance_m=3.0, max_start_distance_m=6.0, prior_model="mapped", mapped=MappedPriorConfig(route=route))
    spec = _log_spec(log_scene, config, 4)
    assert spec.traversal is not None and spec.traversal.log_indices is not None
    assert spec.traversal.log_indices[-1] == 30 and spec.traversal.travel_m == pytest.approx(6.0)


def test_log_without_a_start_in_range_has_no_episode(log_scene: Scene) -> None:
    # The route's farthest pose from the region, x = 1.05 m (column 10), is 8.9 m from it.
    config = _log_config(min_start_distance_m=10.0, max_start_distance_m=12.0)
    assert sample_episode(log_scene, config, np.random.default_rng(0), episode=0, seed=5) is None


def test_log_noise_free_odometry_reproduces_the_log_and_the_prior_is_its_real_scans(log_scene: Scene) -> None:
    spec = _log_spec(log_scene, _log_config(LOG_NO_ODOMETRY_ERROR), 2)
    tv, t0 = spec.traversal, spec.targets[0]
    assert tv is not None and tv.log_indices is not None
    est, true = np.array(tv.estimated_poses), np.array(tv.true_poses)
    np.testing.assert_allclose(est[:, :2], true[:, :2], atol=1e-9)
    np.testing.assert_allclose(wrap_rad(est[:, 2] - true[:, 2]), 0.0, atol=1e-9)  # pi and -pi are one heading
    assert t0.k_m == 0.0 and spec.pvp_error_m == pytest.approx(0.0, abs=1e-9)
    traj = log_scene.workspace.trajectory
    assert traj is not None and traj.ranges_m is not None
    frame = log_scene.grid.frame
    rows = list(tv.log_indices)
    want = scan_grid(frame, LOG_POSES[rows], traj.ranges_m[rows], LOG_BEAMS_RAD, LOG_MAX_RANGE_M, LOG_SCAN_MAP)
    GRIDS.clear()
    got = spec.prior(log_scene).grid
    np.testing.assert_array_equal(got.cells, want.cells)
    assert got.frame == frame
    assert got.cells[0, 50] == OCCUPIED and got.cells[20, 30] == FREE  # the bottom wall, the route
    # The log's scans are not the lidar's: the lidar cast on the true map sees the refrigerator,
    # the log's scans (of the bare room) do not.
    assert got.cells[20, 115] == FREE
    GRIDS.clear()  # grids are kept by traversal and frame: a traversal belongs to one workspace
    cast = mapped_grid(tv, log_scene.opaque, frame, _log_trajectory(with_scans=False))
    assert cast.cells[20, 115] == OCCUPIED
    GRIDS.clear()


def test_log_traversal_without_the_trajectory_is_refused(log_scene: Scene) -> None:
    spec = _log_spec(log_scene, _log_config(), 1)
    assert spec.traversal is not None
    with pytest.raises(ValueError, match="needs the log's trajectory"):
        mapped_grid(spec.traversal, log_scene.opaque, log_scene.grid.frame)


def test_log_traversal_estimate_ends_on_the_start_pose() -> None:
    tv = draw_log_traversal(_log_trajectory(), [LOG_PVP_INDEX], 30, MappedPriorConfig(), np.random.default_rng(3))
    assert tv.log_indices == tuple(range(0, 31))  # the log holds only 9 m of the 20 m before the PVP
    assert tv.estimated_poses[-1] == (LOG_POSES[30, 0], LOG_POSES[30, 1], -math.pi)  # exactly: the anchor
    assert tv.estimated_poses[LOG_PVP_INDEX] != tv.true_poses[LOG_PVP_INDEX]
    assert tv.travel_m == pytest.approx(6.0)


def test_log_traversal_splits_long_steps_for_the_odometry_model() -> None:
    # A straight log of 1 m steps along x, the PVP at x = 2 m, the start at x = 10 m: with only
    # alpha3, each 0.25 m step adds alpha3 * 0.25^2 of length variance, 4 steps a metre, so over
    # 8 m Var = 8 * 4 * 0.01 * 0.0625 = 0.02 m^2 and K = sqrt(5.991 * 0.02) (0.08 m^2 unsplit).
    poses = np.column_stack([np.arange(11.0), np.zeros(11), np.zeros(11)])
    traj = Trajectory(poses, poses.copy(), np.arange(11.0))
    only_alpha3 = OdometryConfig(alpha1=0.0, alpha2=0.0, alpha3=0.01, alpha4=0.0, heading_bias_sd_rad_per_m=0.0)
    config = MappedPriorConfig(route=RouteConfig(before_m=1.5), odometry=only_alpha3)
    tv = draw_log_traversal(traj, [2], 10, config, np.random.default_rng(0))
    assert tv.k_m == (pytest.approx(math.sqrt(5.991 * 0.02)),)
    assert tv.log_indices == tuple(range(0, 11)) and tv.pvp_indices == (2,)  # 1.5 m before: from pose 0
    estimate = np.array(tv.estimated_poses)
    assert estimate.shape == (11, 3)
    np.testing.assert_allclose(estimate[:, 1:], 0.0, atol=1e-12)  # only lengths err
    assert not np.allclose(estimate[:, 0], poses[:, 0])
    with pytest.raises(ValueError, match="before the start"):
        draw_log_traversal(traj, [10], 10, config, np.random.default_rng(0))


def test_log_multi_pvp_candidates_are_log_poses_before_the_first_candidates() -> None:
    # A sofa at x 3.0..3.4 m, y 3.6..3.9 m, 1.55 m from the route: seen from log poses 4 and 5
    # (x = 3.05, 3.55 m) on the way out and 31 and 32 on the way back. The refrigerator's PVP
    # (pose 18) comes after 4 and 5, while no pose before the sofa's sees the refrigerator, so
    # the refrigerator is candidate 0 in every episode.
    ws = _log_workspace()
    cells = ws.grid.cells.copy()
    cells[36:39, 30:34] = OCCUPIED
    sofa = WorldObject(2, "sofa", (3.2, 3.75), (0.4, 0.3))
    scene = Scene(Workspace(ws.name, Grid.from_cells(cells, 0.1), objects=(*ws.objects, sofa), trajectory=ws.trajectory))
    # (the start, x = 5.05 or 5.55 m, lies 2.26 m or more from the sofa, so 0.66 m or more from its region)
    config = _log_config(n_targets=2, min_start_distance_m=0.5, max_start_distance_m=8.0)
    for episode in range(8):
        spec = _log_spec(scene, config, episode)
        tv = spec.traversal
        assert tv is not None and tv.log_indices is not None
        assert [t.object_id for t in spec.targets] == [0, 2]
        pvps = [tv.log_indices[i] for i in tv.pvp_indices]
        assert pvps[0] == LOG_PVP_INDEX and pvps[1] in (4, 5) and tv.log_indices[-1] > LOG_PVP_INDEX
        for t, i in zip(spec.targets, pvps, strict=True):
            assert t.pvp_xy == (LOG_POSES[i, 0], LOG_POSES[i, 1])
            assert t.pred_xy == tv.estimated_poses[i - tv.log_indices[0]][:2]
            assert t.k_m == pytest.approx(tv.k_m[spec.targets.index(t)])
