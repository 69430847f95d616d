"""``run_episode`` on a hand-made map written to disk (SPEC §4, §5, §13).

The map is a 1.2 m x 10 m corridor (12 x 100 cells, one-cell wall) with a refrigerator in its
east end (cells rows 4..7, cols 95..98). The success region is every traversable cell in column
>= 79, so from a start in column c the shortest distance is (79 - c) * 0.1 m.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, fields, replace
from pathlib import Path

import numpy as np
import pytest

from alcon.eval import runner
from alcon.eval.rows import EpisodeRow
from alcon.eval.runner import RunConfig, episode_spec, run_episode
from alcon.eval.store import NAMES, EpisodeStore
from alcon.planners.episode import Step
from alcon.sim.episodes import EpisodeConfig
from alcon.sim.robot import RobotModel
from alcon.sim.scene import ByteLru, Scene
from alcon.world.grid import FREE, OCCUPIED, Grid
from alcon.world.loader import load_workspace
from alcon.world.map_io import grid_to_rosmap, write_ros_map

SPEC_COLUMNS = (
    "episode", "planner", "workspace", "seed",
    "start_x", "start_y", "start_yaw", "target_id", "target_label", "target_x", "target_y", "pvp_x", "pvp_y",
    "k_m", "pred_x", "pred_y", "prior_failed", "n_targets",
    "shortest_m", "path_m", "success", "spl", "soft_spl", "dtg_m", "decisions", "decision_ms_median",
)


def write_corridor(folder: Path) -> Path:
    cells = np.full((12, 100), FREE, dtype=np.uint8)
    cells[0, :] = cells[-1, :] = OCCUPIED
    cells[:, 0] = cells[:, -1] = OCCUPIED
    cells[4:8, 95:99] = OCCUPIED
    yaml = folder / "corridor.yaml"
    write_ros_map(grid_to_rosmap(Grid.from_cells(cells)), yaml)
    sidecar = {
        "format": "alcon.semantics/1", "map": "corridor.yaml", "source": "hand made", "rooms": [], "room_image": None,
        "objects": [{"id": 0, "label": "refrigerator", "center": [9.7, 0.6], "size": [0.4, 0.4], "solid": True}],
    }
    (folder / "corridor.semantics.json").write_text(json.dumps(sidecar))
    return yaml


@pytest.fixture(scope="module")
def run_config(tmp_path_factory: pytest.TempPathFactory) -> RunConfig:
    yaml = write_corridor(tmp_path_factory.mktemp("corridor"))
    episode = EpisodeConfig(min_start_distance_m=4.0, max_start_distance_m=6.0, k_min_m=0.5, k_max_m=2.0)
    return RunConfig((str(yaml),), seed=5, episode=episode, furnish_seed=None)


def test_episode_spec_is_deterministic(run_config: RunConfig) -> None:
    a, b = episode_spec(run_config, 0), episode_spec(run_config, 0)
    assert a is not None and a == b
    c = episode_spec(run_config, 1)
    assert c is not None and c != a
    assert (a.episode, a.seed, c.episode) == (0, 5, 1)


@pytest.fixture(scope="module")
def oracle_run(run_config: RunConfig):
    spec = episode_spec(run_config, 0)
    assert spec is not None
    calls: list[Step] = []
    row = run_episode(run_config, spec, "oracle", trace=calls.append)
    return spec, row, calls


def test_row_has_every_spec_column(oracle_run) -> None:
    _, row, _ = oracle_run
    assert isinstance(row, EpisodeRow)
    assert set(SPEC_COLUMNS) <= {f.name for f in fields(row)}
    assert set(SPEC_COLUMNS) <= set(NAMES)
    assert json.loads(json.dumps(asdict(row))) == asdict(row)


def test_a_run_row_round_trips_through_the_store(oracle_run, tmp_path: Path) -> None:
    _, row, _ = oracle_run
    store = EpisodeStore(tmp_path / "episodes.sqlite")
    try:
        store.add([row])
        assert store.rows() == [row]
    finally:
        store.close()


def test_oracle_succeeds_and_the_row_is_consistent(oracle_run, run_config: RunConfig) -> None:
    spec, row, _ = oracle_run
    assert row.success == 1
    assert row.planner == "oracle" and row.episode == 0 and row.seed == 5
    assert row.workspace == run_config.workspaces[0]
    assert (row.target_id, row.target_label, row.target_x, row.target_y) == (0, "refrigerator", 9.7, 0.6)
    assert row.n_targets == 1 and row.prior_failed == 0 and row.furnish_seed is None
    assert 0.5 <= row.k_m <= 2.0
    assert math.dist((row.pred_x, row.pred_y), (row.pvp_x, row.pvp_y)) <= row.k_m + 1e-9
    assert row.dtg_m == 0.0
    assert row.path_m >= row.shortest_m - 1e-9
    assert row.spl == pytest.approx(row.shortest_m / row.path_m)
    assert row.soft_spl == pytest.approx(row.spl)
    assert 1 <= row.decisions <= 60
    assert row.decision_ms_median >= 0.0
    assert (row.start_x, row.start_y) == spec.start_xy and row.start_yaw == spec.start_yaw


def test_shortest_is_recomputable_from_the_row_and_the_map(oracle_run, ell_from_map) -> None:
    _, row, _ = oracle_run
    start_col = int(row.start_x / 0.1)
    assert row.shortest_m == pytest.approx((79 - start_col) * 0.1)  # by hand
    assert 4.0 - 1e-9 <= row.shortest_m <= 6.0 + 1e-9
    assert ell_from_map(load_workspace(row.workspace), row) == pytest.approx(row.shortest_m, abs=1e-9)


def test_path_is_the_length_of_the_driven_trajectory(oracle_run) -> None:
    _, row, calls = oracle_run
    sim = calls[-1].sim
    steps = np.diff(np.asarray(sim.trajectory), axis=0)
    assert np.abs(steps).max() == 1  # cell by cell
    assert row.path_m == pytest.approx(float(np.hypot(steps[:, 0], steps[:, 1]).sum() * 0.1))
    # One trace call per decision, plus the final state.
    assert len(calls) == row.decisions + 1
    assert calls[-1].final and calls[-1].choice is None
    assert not any(step.final for step in calls[:-1])
    assert all(step.planner is calls[0].planner and step.planner is not None for step in calls)
    # The episode ended where the target was recognised: within 1.6 m of the box.
    box = sim.scene.workspace.objects[0]
    assert box.distance_m(sim.world_xy) <= 1.6


def test_every_planner_runs_the_same_episode(run_config: RunConfig) -> None:
    spec = episode_spec(run_config, 2)
    assert spec is not None
    rows = {p: run_episode(run_config, spec, p) for p in ("rf", "nf", "oracle")}
    episode_cols = [c for c in SPEC_COLUMNS[:18] if c != "planner"] + ["shortest_m"]
    for p in ("nf", "oracle"):
        assert {c: getattr(rows[p], c) for c in episode_cols} == {c: getattr(rows["rf"], c) for c in episode_cols}
    for r in rows.values():
        assert r.success == 1  # a 10 m corridor: every planner finds the fridge
        assert r.spl == pytest.approx(r.shortest_m / max(r.path_m, r.shortest_m))


def test_runs_are_reproducible(run_config: RunConfig) -> None:
    spec = episode_spec(run_config, 1)
    assert spec is not None
    a = run_episode(run_config, spec, "rf")
    b = run_episode(run_config, spec, "rf")
    assert replace(a, decision_ms_median=0.0) == replace(b, decision_ms_median=0.0)


def test_a_failed_episode_reports_distance_to_goal_and_soft_spl(run_config: RunConfig) -> None:
    tight = RunConfig(run_config.workspaces, run_config.seed,
                      EpisodeConfig(min_start_distance_m=4.0, max_start_distance_m=6.0, max_decisions=1),
                      furnish_seed=None)
    spec = episode_spec(tight, 0)
    assert spec is not None
    calls = []
    row = run_episode(tight, spec, "rf", trace=lambda step: calls.append(step.sim))
    assert row.decisions == 1
    assert row.success == 0 and row.spl == 0.0
    end = calls[-1].cell
    # DTG by hand: the distance from the final cell to column 79 (it stays west of the region).
    assert end[1] < 79
    assert row.dtg_m == pytest.approx((79 - end[1]) * 0.1)
    expected = max(0.0, 1 - row.dtg_m / row.shortest_m) * row.shortest_m / max(row.path_m, row.shortest_m)
    assert row.soft_spl == pytest.approx(expected)


def write_fine_corridor(folder: Path, factor: int) -> Path:
    """The corridor with each 0.1 m cell as ``factor`` x ``factor`` cells."""
    coarse = write_corridor(folder)
    ws = load_workspace(coarse)
    cells = np.repeat(np.repeat(ws.grid.cells, factor, axis=0), factor, axis=1)
    yaml = folder / f"corridor{factor}.yaml"
    write_ros_map(grid_to_rosmap(Grid.from_cells(cells, 0.1 / factor)), yaml)
    doc = json.loads((folder / "corridor.semantics.json").read_text())
    (folder / f"corridor{factor}.semantics.json").write_text(json.dumps({**doc, "map": yaml.name}))
    return yaml


def test_a_fine_map_runs_on_the_planning_grid_and_is_judged_on_its_own_cells(tmp_path: Path, ell_from_map) -> None:
    # At 0.05 m the success region starts at fine column 158 (x 7.925 m, 1.575 m from the box).
    yaml = write_fine_corridor(tmp_path, 2)
    config = RunConfig((str(yaml),), seed=5, episode=EpisodeConfig(min_start_distance_m=4.0, max_start_distance_m=6.0),
                       furnish_seed=None)
    spec = episode_spec(config, 0)
    assert spec is not None
    calls: list[Step] = []
    row = run_episode(config, spec, "oracle", trace=calls.append)
    sim = calls[-1].sim
    assert sim.scene.grid.resolution_m == 0.1 and sim.scene.truth.grid.resolution_m == 0.05
    start_col = int(np.floor(row.start_x / 0.05))
    assert row.shortest_m == pytest.approx((158 - start_col) * 0.05)
    assert ell_from_map(load_workspace(row.workspace), row) == pytest.approx(row.shortest_m, abs=1e-9)
    assert row.success == 1 and row.dtg_m == 0.0
    # One decision is not enough: the distance to goal is the fine one of where the robot stopped,
    # the nearer of the two fine columns of its planning cell.
    tight = RunConfig(config.workspaces, config.seed, EpisodeConfig(min_start_distance_m=4.0, max_start_distance_m=6.0,
                                                                    max_decisions=1), furnish_seed=None)
    spec = episode_spec(tight, 0)
    assert spec is not None
    ends: list[tuple[int, int]] = []
    row = run_episode(tight, spec, "rf", trace=lambda step: ends.append(step.sim.cell))
    assert row.success == 0 and row.dtg_m == pytest.approx((158 - (2 * ends[-1][1] + 1)) * 0.05)


def test_scenes_are_cached_within_a_byte_budget(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    a = write_corridor(tmp_path)
    b = tmp_path / "other.yaml"
    b.write_text(a.read_text())
    (tmp_path / "other.semantics.json").write_text((tmp_path / "corridor.semantics.json").read_text().replace("corridor", "other"))
    # A corridor scene holds 17 748 bytes: the grid and mask (1200 each), int16 ids (2400) and the
    # sensor's padded opacity (78 x 166); with its goal field (10 800) and region (2048), 30 596.
    scenes: ByteLru[tuple[str, int | None, RobotModel], Scene] = ByteLru(2 * 17_748 + 1000, lambda s: s.nbytes)
    monkeypatch.setattr(runner, "SCENES", scenes)
    first = runner.scene_for(str(a), None, RobotModel())
    assert first.nbytes == 17_748
    assert runner.scene_for(str(b), None, RobotModel()) is not first and len(scenes) == 2
    first.goal_field([0])
    assert runner.scene_for(str(a), None, RobotModel()) is first and first.nbytes == 30_596
    assert list(scenes) == [(str(a), None, RobotModel())]  # 30 596 + 17 748 > 36 496: the other scene went
    assert scenes.nbytes == 30_596


def test_an_episode_first_draws_the_workspace_it_is_on() -> None:
    config = RunConfig(("procedural:0", "procedural:1", "procedural:2"), seed=2)
    for e in range(4):
        spec = episode_spec(config, e)
        assert spec is not None and runner.first_workspace(config, e) == spec.workspace


def test_the_robot_radius_reaches_the_scene_the_planners_and_the_rows() -> None:
    """A 0.3 m robot runs other episodes than the 0.18 m default, and keeps its clearance."""
    from scipy import ndimage

    wide = RunConfig(("procedural:2",), 5, robot=RobotModel(radius_m=0.3))
    spec = episode_spec(wide, 0)
    assert spec is not None
    stood: list[tuple[int, int]] = []
    row = run_episode(wide, spec, "nf", trace=lambda step: stood.extend(step.sim.trajectory[len(stood):]))
    # Pinned: the default robot's episode 0 starts at (85, 122), l 7.252691 m, path 56.930361 m, 16 decisions.
    assert spec.start_cell == (84, 117) and spec.shortest_m == pytest.approx(7.204163, abs=1e-6)
    assert (row.path_m, row.decisions, row.success) == (pytest.approx(39.591883, abs=1e-6), 10, 1)
    scene = runner.scene_for(spec.workspace, wide.furnish_seed, wide.robot)
    clearance_m = ndimage.distance_transform_edt(scene.grid.cells == FREE) * scene.grid.resolution_m
    cells = np.array(stood)
    assert clearance_m[cells[:, 0], cells[:, 1]].min() >= 0.3
