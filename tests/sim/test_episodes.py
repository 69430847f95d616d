"""LD-ALC episode sampling and the drifted prior (SPEC §4) on a hand-made corridor.

The corridor is 12 x 100 cells (1.2 m x 10 m) with a one-cell wall all round, so the robot's
centre may be in rows 2..9 and columns 2..97. A refrigerator fills cells rows 4..7, cols 95..98
(box x 9.5..9.9 m, y 0.4..0.8 m). Its success region is every traversable cell with x >= 7.95 m
(column >= 79, 1.55 m from the box's west face), which sees the box down the open corridor; so
the geodesic distance from a cell in column c <= 79 to it is exactly (79 - c) * 0.1 m.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial

import numpy as np
import pytest

from alcon.errors import AlconError
from alcon.sim.episodes import EpisodeConfig, sample_episode
from alcon.sim.prior import Drift, Prior
from alcon.sim.scene import Scene
from alcon.world.generator import generate_home
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid
from alcon.world.workspace import Workspace


@pytest.fixture(scope="module")
def scene(corridor: Callable[..., Workspace]) -> Scene:
    return Scene(corridor())


@pytest.fixture(scope="module")
def room_scene(corridor: Callable[..., Workspace]) -> Scene:
    return Scene(corridor(with_rooms=True))


def test_hand_made_corridor_geometry(scene: Scene) -> None:
    assert scene.workspace.object_cells(scene.workspace.objects[0]).tolist() == [[r, c] for r in range(4, 8) for c in range(95, 99)]
    # 8 rows x 96 columns, minus the 6 x 4 cells next to the fridge (rows 3..8, cols 94..97).
    assert scene.traversable.sum() == 8 * 96 - 24
    region = scene.success_region(0)
    assert region[:, 1].min() == 79 and region[:, 1].max() == 97
    assert len(region) == 8 * 19 - 24  # columns 79..97 of rows 2..9, less the fridge's neighbours
    field = scene.goal_field([0])
    assert field.distance_m[5, 30] == pytest.approx(4.9)
    assert field.distance_m[2, 40] == pytest.approx(3.9)


def config(**kw: float) -> EpisodeConfig:
    base = dict(min_start_distance_m=4.0, max_start_distance_m=6.0)
    base.update(kw)
    return EpisodeConfig(**base)  # type: ignore[arg-type]


def test_start_respects_the_start_distance_bounds(scene: Scene) -> None:
    cols = set()
    for seed in range(40):
        spec = sample_episode(scene, config(), np.random.default_rng(seed), episode=3, seed=11)
        assert spec is not None
        r, c = spec.start_cell
        assert scene.traversable[r, c]
        assert 19 <= c <= 39  # (79 - c) * 0.1 in [4, 6]
        assert spec.shortest_m == pytest.approx((79 - c) * 0.1)
        assert 4.0 - 1e-9 <= spec.shortest_m <= 6.0 + 1e-9
        assert spec.start_xy == pytest.approx(tuple(scene.grid.cell_to_world(spec.start_cell)))
        assert -math.pi <= spec.start_yaw <= math.pi
        assert (spec.episode, spec.seed, spec.workspace) == (3, 11, "corridor")
        cols.add(c)
    assert len(cols) > 10  # the start is drawn over the whole band, not one cell


def test_no_start_in_range_means_no_episode(scene: Scene) -> None:
    # The far end is 7.7 m from the region: a 9..12 m band is empty.
    assert sample_episode(scene, config(min_start_distance_m=9.0, max_start_distance_m=12.0), np.random.default_rng(0)) is None


def test_pvp_is_in_the_success_region(scene: Scene) -> None:
    for seed in range(20):
        spec = sample_episode(scene, config(), np.random.default_rng(seed))
        assert spec is not None
        (t,) = spec.targets
        assert (t.object_id, t.label, t.target_xy, t.target_size_xy) == (0, "refrigerator", (9.7, 0.6), (0.4, 0.4))
        r, c = t.pvp_cell
        assert scene.traversable[r, c]
        assert scene.workspace.objects[0].distance_m(np.array(t.pvp_xy)) <= 1.6
        assert t.pvp_xy == pytest.approx(tuple(scene.grid.cell_to_world(t.pvp_cell)))
        fridge = scene.workspace.object_cells(scene.workspace.objects[0])
        los = scene.sensor.line_of_sight(np.repeat([[r, c]], len(fridge), axis=0), fridge)
        assert los.any()


def test_prediction_is_within_k_without_failures(scene: Scene) -> None:
    ks = []
    for seed in range(60):
        spec = sample_episode(scene, config(k_min_m=0.5, k_max_m=3.0), np.random.default_rng(seed))
        assert spec is not None
        (t,) = spec.targets
        assert 0.5 <= t.k_m <= 3.0
        assert not t.prior_failed
        assert math.dist(t.pred_xy, t.pvp_xy) <= t.k_m + 1e-9
        assert abs(t.rotation_rad) <= math.radians(3.0) + 1e-12
        ks.append(t.k_m)
    assert max(ks) - min(ks) > 1.5  # K is drawn per episode


def test_prediction_is_two_to_four_k_away_on_failure(scene: Scene) -> None:
    for seed in range(60):
        spec = sample_episode(scene, config(k_min_m=1.0, k_max_m=2.0, prior_failure_rate=1.0), np.random.default_rng(seed))
        assert spec is not None
        (t,) = spec.targets
        assert t.prior_failed
        assert 1.0 <= t.k_m <= 2.0  # the planner is still told K
        assert 2 * t.k_m - 1e-9 <= math.dist(t.pred_xy, t.pvp_xy) <= 4 * t.k_m + 1e-9


def test_failure_with_rooms_predicts_another_room_or_far_away(room_scene: Scene) -> None:
    ws = room_scene.workspace
    assert ws.room_ids is not None
    kinds = set()
    for seed in range(60):
        spec = sample_episode(room_scene, config(k_min_m=0.5, k_max_m=1.0, prior_failure_rate=1.0), np.random.default_rng(seed))
        assert spec is not None
        (t,) = spec.targets
        own = ws.room_ids[t.pvp_cell]
        assert own == 2
        pred_cell = tuple(ws.grid.world_to_cell(np.array(t.pred_xy)))
        d = math.dist(t.pred_xy, t.pvp_xy)
        if room_scene.grid.frame.contains(np.array(pred_cell)) and ws.room_ids[pred_cell] == 1:
            assert room_scene.traversable[pred_cell]
            assert t.pred_xy == pytest.approx(tuple(ws.grid.cell_to_world(pred_cell)))  # a cell centre
            kinds.add("room")
        else:
            assert 2 * t.k_m - 1e-9 <= d <= 4 * t.k_m + 1e-9
            kinds.add("far")
    assert kinds == {"room", "far"}


def test_same_seed_same_episode(scene: Scene) -> None:
    cfg = config(prior_failure_rate=0.5)
    a = sample_episode(scene, cfg, np.random.default_rng([4, 2]), episode=2, seed=4)
    b = sample_episode(scene, cfg, np.random.default_rng([4, 2]), episode=2, seed=4)
    c = sample_episode(scene, cfg, np.random.default_rng([4, 3]), episode=2, seed=4)
    assert a == b
    assert a != c


def test_multi_target_needs_enough_objects(scene: Scene) -> None:
    assert sample_episode(scene, config(n_targets=2), np.random.default_rng(0)) is None


def test_bad_config_is_refused() -> None:
    with pytest.raises(AlconError, match="k-min"):
        EpisodeConfig(k_min_m=-1.0)
    with pytest.raises(AlconError, match="must not exceed"):
        EpisodeConfig(k_min_m=3.0, k_max_m=2.0)
    with pytest.raises(AlconError, match="prior-failure-rate"):
        EpisodeConfig(prior_failure_rate=1.5)
    with pytest.raises(AlconError, match="targets"):
        EpisodeConfig(n_targets=0)
    assert EpisodeConfig().budget == {"decisions": 60, "path_m": 150.0}


# ------------------------------------------------------------------------------------------
# Prior


def marker_grid() -> tuple[Grid, tuple[float, float]]:
    """41 x 41 free, one occupied cell at (20, 30): 1.0 m east of the pivot cell (20, 20)."""
    cells = np.full((41, 41), FREE, dtype=np.uint8)
    cells[20, 30] = OCCUPIED
    grid = Grid.from_cells(cells)
    pivot = grid.cell_to_world((20, 20))
    return grid, (float(pivot[0]), float(pivot[1]))


def test_prior_grid_is_the_truth_translated_by_the_offset() -> None:
    grid, pvp = marker_grid()
    drift = Drift(pvp, (0.3, -0.2), 0.0)
    prior = Prior(partial(drift.moved_grid, grid), ((pvp[0] + 0.3, pvp[1] - 0.2),), (1.0,))
    # x + 0.3 m is 3 columns, y - 0.2 m is 2 rows down.
    assert np.argwhere(prior.grid.cells == OCCUPIED).tolist() == [[18, 33]]
    assert (prior.grid.cells[0:39, 3:41] == grid.cells[2:41, 0:38]).all()
    # Cells that come from outside the truth are unknown: 2 rows and 3 columns.
    assert (prior.grid.cells == UNKNOWN).sum() == 2 * 41 + 3 * 41 - 2 * 3
    assert (prior.grid.cells[39:, :] == UNKNOWN).all() and (prior.grid.cells[:, :3] == UNKNOWN).all()
    assert prior.grid.frame == grid.frame
    assert drift.apply(grid.cell_to_world((20, 30))) == pytest.approx(grid.cell_to_world((18, 33)))


def test_prior_rotation_turns_about_the_pvp() -> None:
    grid, pvp = marker_grid()
    drift = Drift(pvp, (0.3, -0.2), math.pi / 2)
    prior = Prior(partial(drift.moved_grid, grid), ((pvp[0] + 0.3, pvp[1] - 0.2),), (1.0,))
    # 1 m east of the PVP turns to 1 m north of it, then moves by the offset: (20+10-2, 20+3).
    assert np.argwhere(prior.grid.cells == OCCUPIED).tolist() == [[28, 23]]
    assert drift.apply(np.array(grid.cell_to_world((20, 30)))) == pytest.approx(grid.cell_to_world((28, 23)))
    assert drift.apply(np.array(pvp)) == pytest.approx((pvp[0] + 0.3, pvp[1] - 0.2))


def test_episode_prior_moves_a_wall_cell_by_the_offset(scene: Scene) -> None:
    # K <= 0.4 m: the fridge's corner cell (4, 95) moves by at most 4 cells and stays on the grid.
    spec = sample_episode(scene, config(prior_rotation_deg=0.0, k_min_m=0.2, k_max_m=0.4), np.random.default_rng(5))
    assert spec is not None
    (t,) = spec.targets
    assert t.rotation_rad == 0.0
    prior = spec.prior(scene)
    assert prior.predictions_xy == (t.pred_xy,) and prior.k_m == (t.k_m,)
    e_rows = (t.pred_xy[1] - t.pvp_xy[1]) / 0.1
    e_cols = (t.pred_xy[0] - t.pvp_xy[0]) / 0.1
    truth = scene.grid.cells
    checked = 0
    for r, c in [(4, 95), (7, 98), (0, 50), (11, 20), (6, 99), (5, 0)]:  # fridge corners and walls
        pr, pc = int(round(r + e_rows)), int(round(c + e_cols))
        if 0 <= pr < 12 and 0 <= pc < 100:
            assert prior.grid.cells[pr, pc] == truth[r, c] == OCCUPIED
            checked += 1
    assert checked >= 2
    # Every truth cell that lands inside the grid keeps its value.
    rr, cc = np.mgrid[0:12, 0:100]
    pr, pc = np.rint(rr + e_rows).astype(int), np.rint(cc + e_cols).astype(int)
    inside = (pr >= 0) & (pr < 12) & (pc >= 0) & (pc < 100)
    assert (prior.grid.cells[pr[inside], pc[inside]] == truth[rr[inside], cc[inside]]).all()
    assert inside.sum() > 0


def test_goal_fields_reach_the_farthest_start_plus_the_path_budget() -> None:
    """One rule for how far goal fields reach: 30 m + 150 m + the 10 m margin by default."""
    from alcon.planners.registry import make_planner
    from alcon.sim.episodes import GOAL_REACH_MARGIN_M

    assert EpisodeConfig().goal_reach_m == 30.0 + 150.0 + GOAL_REACH_MARGIN_M == 190.0
    wide = EpisodeConfig(max_start_distance_m=40.0, max_path_m=250.0)
    assert wide.goal_reach_m == 300.0
    spec = sample_episode(Scene(generate_home(2)), wide, np.random.default_rng(0))
    assert spec is not None
    oracle_map = make_planner("oracle-map", truth=spec, episode=wide, furnish_seed=None)
    assert oracle_map.config.limit_m == 300.0  # type: ignore[attr-defined]
