"""Episodes in the changed world (SPEC §4.2): ℓ there, the prior of the old world, the rows."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from alcon.eval.runner import RunConfig, episode_scene, episode_simulation, episode_spec, run_episode, scene_for
from alcon.planners.registry import changed_truth
from alcon.sim.changed import START_CLEAR_M, changed_episode, changed_scene, oracle_goal_cells, shortest_m
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, TargetSpec
from alcon.sim.scene import Scene
from alcon.world.change import ChangeConfig
from alcon.world.grid import FREE, OCCUPIED, Grid
from alcon.world.workspace import Workspace, WorldObject

CHANGED = EpisodeConfig(change=ChangeConfig(rate=0.4))
HOMES = tuple(f"procedural:{i}" for i in range(4))


def _hall(chair_in_gap: bool) -> Workspace:
    """8 m x 4 m, a wall at columns 40-41 with a 1.7 m opening at rows 24-40. With ``chair_in_gap``
    a 0.9 m gap at rows 1-9 of the wall is filled by a chair, the short way from the start (row 5,
    col 10) to the cabinet (x 7.0-7.4, y 0.1-0.5); else the wall is closed there and the chair
    stands in the open at x 2.0-2.4, y 3.0-3.4."""
    cells = np.full((42, 82), OCCUPIED, np.uint8)
    cells[1:41, 1:81] = FREE
    cells[1:24, 40:42] = OCCUPIED
    chair = WorldObject(0, "chair", (4.1, 0.55), (0.2, 0.9)) if chair_in_gap else WorldObject(0, "chair", (2.2, 3.2), (0.4, 0.4))
    cabinet = WorldObject(1, "cabinet", (7.2, 0.3), (0.4, 0.4))
    ws = Workspace("hall", Grid.from_cells(cells), objects=(chair, cabinet))
    for obj in ws.objects:
        oc = ws.object_cells(obj)
        cells[oc[:, 0], oc[:, 1]] = OCCUPIED
    return replace(ws, grid=Grid.from_cells(cells))


def _hall_spec(scene: Scene) -> EpisodeSpec:
    region = scene.success_region(1)
    pvp = tuple(int(v) for v in region[0])
    pvp_xy = tuple(float(v) for v in scene.grid.cell_to_world(pvp))
    target = TargetSpec(1, "cabinet", (7.2, 0.3), (0.4, 0.4), pvp, pvp_xy, 1.0, pvp_xy, 0.0, False)  # type: ignore[arg-type]
    start_xy = tuple(float(v) for v in scene.grid.cell_to_world((5, 10)))
    spec = EpisodeSpec(0, 0, "hall", (5, 10), start_xy, 0.0, (target,), 0.0)  # type: ignore[arg-type]
    return replace(spec, shortest_m=shortest_m(scene, spec, EpisodeConfig().goal_reach_m))


ALL_REMOVED = EpisodeConfig(change=ChangeConfig(rate=1.0, remove_share=1.0))


def test_removing_furniture_that_would_shorten_l_keeps_it_in_place() -> None:
    scene = Scene(_hall(chair_in_gap=True))
    spec = _hall_spec(scene)
    # Without the chair the way runs straight along row 5 through the gap to the success region's
    # edge at x = 7.0 - 1.6 (44 cells); round the wall's end it is 1.5 m longer.
    open_cells = scene.workspace.grid.cells.copy()
    open_cells[tuple(scene.workspace.object_cells(scene.workspace.objects[0]).T)] = FREE
    gone = replace(scene.workspace.objects[0], solid=False, present=False)
    without = Scene(replace(scene.workspace, grid=Grid.from_cells(open_cells), objects=(gone, scene.workspace.objects[1])))
    assert shortest_m(without, spec, math.inf) == pytest.approx(4.4)
    assert spec.shortest_m > 5.9
    changed = changed_episode(scene, spec, ALL_REMOVED)
    assert changed.change is not None and changed.change.objects == ()
    assert changed.shortest_m >= spec.shortest_m - 1e-9 and math.isfinite(changed.shortest_m)
    new, _ = changed_scene(scene, spec, ALL_REMOVED)
    assert new.workspace.objects[0].present
    chair = scene.workspace.object_cells(scene.workspace.objects[0])
    assert (new.grid.cells[chair[:, 0], chair[:, 1]] == OCCUPIED).all()


def test_removing_furniture_off_the_way_is_kept() -> None:
    scene = Scene(_hall(chair_in_gap=False))
    spec = _hall_spec(scene)
    changed = changed_episode(scene, spec, ALL_REMOVED)
    assert changed.change is not None
    assert [(m.object_id, m.new_bounds_xy) for m in changed.change.objects] == [(0, None)]
    assert changed.shortest_m == pytest.approx(spec.shortest_m)
    new, _ = changed_scene(scene, spec, ALL_REMOVED)
    assert not new.workspace.objects[0].present
    chair = scene.workspace.object_cells(scene.workspace.objects[0])
    assert (new.grid.cells[chair[:, 0], chair[:, 1]] == FREE).all()


@pytest.mark.parametrize("name", HOMES)
def test_a_changed_episode_has_a_finite_l_never_shorter_than_the_unchanged(name: str) -> None:
    before = episode_spec(RunConfig((name,), seed=3), 1)
    after = episode_spec(RunConfig((name,), seed=3, episode=CHANGED), 1)
    assert before is not None and after is not None and before.change is None and after.change is not None
    assert replace(after, shortest_m=before.shortest_m, change=None) == before  # the same draws
    assert math.isfinite(after.shortest_m) and after.shortest_m >= before.shortest_m - 1e-9
    run = RunConfig((name,), seed=3, episode=CHANGED)
    scene = episode_scene(after, CHANGED, run.furnish_seed, run.robot)
    assert scene.traversable[after.start_cell]
    # No moved object covers the start's disc.
    for m in after.change.objects:
        if m.new_bounds_xy is not None:
            x0, y0, x1, y1 = m.new_bounds_xy
            dx, dy = max(x0 - after.start_xy[0], after.start_xy[0] - x1, 0), max(y0 - after.start_xy[1], after.start_xy[1] - y1, 0)
            assert math.hypot(dx, dy) > START_CLEAR_M - 0.1


def test_the_homes_change_and_rate_zero_changes_nothing() -> None:
    specs = [episode_spec(RunConfig((name,), seed=3, episode=CHANGED), 1) for name in HOMES]
    assert sum(s.change.n_doors_closed + s.change.n_objects_moved for s in specs if s and s.change) > 0
    same = episode_spec(RunConfig((HOMES[0],), seed=3, episode=EpisodeConfig(change=ChangeConfig(rate=0.0))), 1)
    assert same == episode_spec(RunConfig((HOMES[0],), seed=3), 1)


def test_the_prior_shows_the_old_world_and_the_robot_runs_in_the_new() -> None:
    run = RunConfig((HOMES[0],), seed=3, episode=CHANGED)
    spec = episode_spec(run, 1)
    assert spec is not None and spec.change is not None and spec.change.n_doors_closed + spec.change.n_objects_moved > 0
    old = scene_for(spec.workspace, run.furnish_seed, run.robot)
    sim = episode_simulation(spec, run.episode, run.furnish_seed, run.robot, spec.sim_rng())
    assert sim.scene is episode_scene(spec, run.episode, run.furnish_seed, run.robot)
    assert sim.scene is not old and not np.array_equal(sim.scene.grid.cells, old.grid.cells)
    assert np.array_equal(sim.prior.grid.cells, spec.prior(old).grid.cells)
    assert not np.array_equal(sim.prior.grid.cells, spec.prior(sim.scene).grid.cells)


def test_the_row_counts_what_changed() -> None:
    run = RunConfig((HOMES[0],), seed=3, episode=CHANGED)
    spec = episode_spec(run, 1)
    assert spec is not None and spec.change is not None
    row = run_episode(run, spec, "nf")
    assert (row.doors_closed, row.objects_moved, row.candidates_blocked) == (
        spec.change.n_doors_closed, spec.change.n_objects_moved, spec.change.n_candidates_blocked)
    assert row.shortest_m == spec.shortest_m
    plain = run_episode(RunConfig((HOMES[0],), seed=3), episode_spec(RunConfig((HOMES[0],), seed=3), 1), "nf")  # type: ignore[arg-type]
    assert (plain.doors_closed, plain.objects_moved, plain.candidates_blocked) == (0, 0, 0)


def test_oracle_map_plans_on_the_changed_worlds_map() -> None:
    run = RunConfig((HOMES[0],), seed=3, episode=CHANGED)
    spec = episode_spec(run, 1)
    assert spec is not None and spec.change is not None and spec.change.n_doors_closed > 0
    world, graph, goals = changed_truth(spec, run.episode, run.furnish_seed, run.robot)
    scene = episode_scene(spec, run.episode, run.furnish_seed, run.robot)
    assert np.array_equal(world.cells, scene.grid.cells)
    assert not np.array_equal(world.cells, scene_for(spec.workspace, run.furnish_seed, run.robot).grid.cells)
    row = run_episode(run, spec, "oracle-map")
    assert row.success == 1 and row.path_m >= row.shortest_m - 0.5
    assert goals.tolist() == [list(t.pvp_cell) for t in spec.targets]  # the change left the landmark in view


@pytest.mark.parametrize(("pvp", "goal"), [((2, 54), (2, 54)), ((3, 50), (3, 54)), ((3, 40), (3, 54))])
def test_an_oracle_is_sent_where_its_landmark_is_seen(pvp: tuple[int, int], goal: tuple[int, int]) -> None:
    # The cabinet's box starts at x = 7.0, the recognition radius is 1.6 m: along row 3 the success
    # region starts at column 54 (centre 5.45 m). A PVP in it stays; one at column 50 is sent four
    # cells east, the first region cell on its way; one in the wall (column 40), which no way
    # leaves, to the nearest region cell.
    scene = Scene(_hall(chair_in_gap=False))
    spec = _hall_spec(scene)
    assert spec.targets[0].pvp_cell == (2, 54)
    xy = tuple(float(v) for v in scene.grid.cell_to_world(pvp))
    moved = replace(spec, targets=(replace(spec.targets[0], pvp_cell=pvp, pvp_xy=xy),))
    assert oracle_goal_cells(scene, moved).tolist() == [list(goal)]


def test_the_oracles_reach_a_landmark_the_change_hid_from_its_pvp() -> None:
    # A moved object hides the cabinet from its PVP (74, 28): told the PVP, oracle-map stopped
    # there 5 m from success; sent to (80, 64), which sees it, every oracle succeeds.
    run = RunConfig((HOMES[0],), seed=3, episode=CHANGED)
    spec = episode_spec(run, 3)
    assert spec is not None and spec.change is not None and spec.targets[0].pvp_cell == (74, 28)
    scene = episode_scene(spec, run.episode, run.furnish_seed, run.robot)
    old = scene_for(spec.workspace, run.furnish_seed, run.robot)
    oid = spec.targets[0].object_id
    assert ((old.success_region(oid) == (74, 28)).all(axis=1).any()
            and not (scene.success_region(oid) == (74, 28)).all(axis=1).any())
    goals = changed_truth(spec, run.episode, run.furnish_seed, run.robot)[2]
    assert goals.tolist() == [[80, 64]] and (scene.success_region(oid) == (80, 64)).all(axis=1).any()
    for name in ("oracle", "oracle-map", "oracle-undrifted"):
        assert run_episode(run, spec, name).success == 1, name
