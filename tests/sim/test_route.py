"""The earlier traversal (SPEC §4.1) on hand-made traversable masks of 0.1 m cells.

The two-room mask is 60 x 100 cells (10 m x 6 m, origin 0, 0): a wall fills columns 48..51 for
rows 0..39, so the rooms meet through a 2 m door in rows 40..59. The PVP is cell (10, 20), the
left room's lower part, facing a target at (1.5, 0.5) m; the start is cell (10, 80), in the right room.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from alcon.errors import AlconError
from alcon.sim.route import Route, RouteConfig, sample_route, segment_clear, taut_polyline
from alcon.world.geodesic import GridGraph
from alcon.world.grid import GridFrame

PVP, START, TARGET = (10, 20), (10, 80), (1.5, 0.5)


def two_rooms() -> tuple[GridGraph, GridFrame]:
    mask = np.ones((60, 100), dtype=bool)
    mask[0:40, 48:52] = False
    return GridGraph.build(mask, 0.1), GridFrame(mask.shape, 0.1, (0.0, 0.0))


def route(seed: int, **kw: float) -> Route:
    graph, frame = two_rooms()
    return sample_route(graph, frame, PVP, TARGET, START, RouteConfig(**kw), np.random.default_rng(seed))  # type: ignore[arg-type]


def test_segment_clear_by_hand() -> None:
    mask = np.ones((5, 5), dtype=bool)
    assert segment_clear(mask, (0.5, 0.5), (4.5, 4.5))
    mask[2, 2] = False
    assert not segment_clear(mask, (0.5, 0.5), (4.5, 4.5))  # through the blocked centre
    assert segment_clear(mask, (0.5, 0.5), (0.5, 4.5))  # along row 0
    assert not segment_clear(mask, (0.5, 0.5), (0.5, 5.5))  # leaves the grid
    # A line on the border between rows 0 and 1 owns the cells on both sides.
    assert segment_clear(mask, (1.0, 0.5), (1.0, 3.5))
    mask[0, 2] = False
    assert not segment_clear(mask, (1.0, 0.5), (1.0, 3.5))
    # The diagonal from cell (1, 1) to (2, 2) squeezes through the corner between blocked (1, 2) and (2, 1).
    squeeze = np.ones((4, 4), dtype=bool)
    squeeze[1, 2] = squeeze[2, 1] = False
    assert not segment_clear(squeeze, (1.5, 1.5), (2.5, 2.5))
    assert segment_clear(squeeze, (1.5, 1.5), (1.5, 0.5))


def test_taut_polyline_of_an_l_shaped_path() -> None:
    path = np.array([(0, c) for c in range(6)] + [(r, 5) for r in range(1, 6)])
    open_room = np.ones((6, 6), dtype=bool)
    np.testing.assert_array_equal(taut_polyline(open_room, path), [[0.5, 0.5], [5.5, 5.5]])
    corridor = np.zeros((6, 6), dtype=bool)
    corridor[path[:, 0], path[:, 1]] = True  # only the path itself: the corner cannot be cut
    np.testing.assert_array_equal(taut_polyline(corridor, path), [[0.5, 0.5], [0.5, 5.5], [5.5, 5.5]])
    np.testing.assert_array_equal(taut_polyline(corridor, path[:1]), [[0.5, 0.5]])


def check_route(r: Route, graph: GridGraph, frame: GridFrame, config: RouteConfig) -> None:
    poses = r.world_poses
    assert poses.shape[1] == 3 and poses.dtype == np.float64
    cells = frame.world_to_cell(poses[:, :2])
    assert graph.mask[cells[:, 0], cells[:, 1]].all()  # every pose is traversable
    steps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert steps.max() <= config.step_m + 1e-9 and steps.min() > 0.0
    np.testing.assert_allclose(poses[r.pvp_index, :2], frame.cell_to_world(PVP), atol=1e-12)
    np.testing.assert_allclose(poses[-1, :2], frame.cell_to_world(START), atol=1e-12)
    assert abs(r.travel_m - r.planned_travel_m) <= config.step_m
    assert r.travel_m == pytest.approx(float(steps[r.pvp_index :].sum()))
    assert r.before_travel_m == pytest.approx(config.before_m, abs=1e-9)
    pvp_xy = poses[r.pvp_index, :2]
    assert poses[r.pvp_index, 2] == pytest.approx(math.atan2(TARGET[1] - pvp_xy[1], TARGET[0] - pvp_xy[0]))
    d = np.diff(poses[:, :2], axis=0)
    along = np.arctan2(d[:, 1], d[:, 0])
    moving = np.arange(len(poses) - 1) != r.pvp_index
    turn = (poses[:-1, 2] - along + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(turn[moving], 0.0, atol=1e-12)  # heading along the motion
    assert abs(turn[-1]) < 1e-12 or poses[-1, 2] == pytest.approx(along[-1])
    assert np.all((poses[:, 2] >= -math.pi) & (poses[:, 2] < math.pi))


@pytest.mark.parametrize("seed", range(12))
def test_a_route_meets_its_length_and_ends_at_the_start(seed: int) -> None:
    graph, frame = two_rooms()
    config = RouteConfig()
    r = sample_route(graph, frame, PVP, TARGET, START, config, np.random.default_rng(seed))
    assert config.travel_min_m <= r.planned_travel_m <= config.travel_max_m
    check_route(r, graph, frame, config)


def test_a_fixed_travel_length() -> None:
    r = route(5, travel_min_m=42.0, travel_max_m=42.0, before_m=7.5, step_m=0.2)
    assert r.planned_travel_m == 42.0 and abs(r.travel_m - 42.0) <= 0.2
    assert r.before_travel_m == pytest.approx(7.5)


def test_when_the_start_is_farther_than_l_the_route_goes_straight_there() -> None:
    """No wall between the two cells: the direct taut path is the 6 m line along row 10."""
    graph, frame = two_rooms()
    config = RouteConfig(travel_min_m=1.0, travel_max_m=1.0, before_m=0.0)
    mask = graph.mask.copy()
    mask[0:40, 48:52] = True
    r = sample_route(GridGraph.build(mask, 0.1), frame, PVP, TARGET, START, config, np.random.default_rng(2))
    assert r.pvp_index == 0 and r.planned_travel_m == pytest.approx(6.0) and r.travel_m == pytest.approx(6.0)
    np.testing.assert_allclose(r.world_poses[:, 1], 1.05)
    np.testing.assert_allclose(r.world_poses[1:, 2], 0.0)
    assert len(r.world_poses) == 25  # 6 m in 24 steps of 0.25 m


def test_a_route_is_deterministic_for_a_seed() -> None:
    a, b, c = route(7), route(7), route(8)
    assert np.array_equal(a.world_poses, b.world_poses) and a.pvp_index == b.pvp_index and a.travel_m == b.travel_m
    assert not np.array_equal(a.world_poses[: len(c.world_poses)], c.world_poses[: len(a.world_poses)])


def test_a_route_through_a_procedural_home() -> None:
    from alcon.sim.episodes import EpisodeConfig, sample_episode
    from alcon.sim.scene import Scene
    from alcon.world.catalog import open_workspace

    scene = Scene(open_workspace("procedural:3", None))
    config = RouteConfig()
    for seed in range(4):
        spec = sample_episode(scene, EpisodeConfig(), np.random.default_rng(seed))
        assert spec is not None
        t = spec.targets[0]
        r = sample_route(scene.graph, scene.grid.frame, t.pvp_cell, t.target_xy, spec.start_cell, config, np.random.default_rng(seed))
        cells = scene.grid.world_to_cell(r.world_poses[:, :2])
        assert scene.traversable[cells[:, 0], cells[:, 1]].all()
        assert tuple(cells[-1]) == spec.start_cell and tuple(cells[r.pvp_index]) == t.pvp_cell
        assert abs(r.travel_m - r.planned_travel_m) <= config.step_m


def unreachable() -> tuple[GridGraph, GridFrame, NDArray[np.bool_]]:
    graph, frame = two_rooms()
    mask = graph.mask.copy()
    mask[:, 48:52] = False  # no door
    return GridGraph.build(mask, 0.1), frame, mask


def test_bad_cells_and_configs_are_refused() -> None:
    graph, frame = two_rooms()
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="PVP cell"):
        sample_route(graph, frame, (10, 49), TARGET, START, RouteConfig(), rng)
    with pytest.raises(ValueError, match="start cell"):
        sample_route(graph, frame, PVP, TARGET, (60, 80), RouteConfig(), rng)
    walled, frame, _ = unreachable()
    with pytest.raises(ValueError, match="cannot be reached"):
        sample_route(walled, frame, PVP, TARGET, START, RouteConfig(), rng)
    with pytest.raises(AlconError, match="travel-min"):
        RouteConfig(travel_min_m=50.0, travel_max_m=40.0)
    with pytest.raises(AlconError, match="step"):
        RouteConfig(step_m=0.0)
    with pytest.raises(AlconError, match="before"):
        RouteConfig(before_m=-1.0)
