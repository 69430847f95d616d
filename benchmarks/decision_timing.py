"""Median time of one planner decision on a 480×480-cell internal map (issues: core, learning).

The internal map is a 48 m × 48 m crop of a real office floor, known out to 20 m of geodesic
distance from the robot and unknown beyond, so it has real frontiers and a real traversable graph.
Run on one core:  taskset -c 0 python benchmarks/decision_timing.py [--planner nf] [--repeat 50]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from alcon.planners.registry import make_planner
from alcon.planning.decision import Decision
from alcon.sim.detection import Detection
from alcon.sim.episodes import EpisodeConfig, sample_episode
from alcon.sim.observation import Observation
from alcon.sim.robot import RobotModel
from alcon.sim.scene import Scene
from alcon.world.catalog import open_workspace
from alcon.world.grid import UNKNOWN, Grid

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "workspaces" / "buildings"


def internal_map(scene: Scene, size: int = 480, known_m: float = 20.0) -> tuple[Grid, tuple[int, int]]:
    rows, cols = scene.grid.shape
    cells = np.argwhere(scene.traversable)
    centre = cells[np.argmin(((cells - (rows // 2, cols // 2)) ** 2).sum(axis=1))]
    r0 = int(np.clip(centre[0] - size // 2, 0, max(rows - size, 0)))
    c0 = int(np.clip(centre[1] - size // 2, 0, max(cols - size, 0)))
    field = scene.graph.field(centre[None, :], limit_m=known_m)
    known = np.isfinite(field.distance_m)
    from scipy import ndimage

    known = ndimage.binary_dilation(known, iterations=3)  # walls next to the known floor are seen
    cells_out = np.where(known, scene.grid.cells, UNKNOWN).astype(np.uint8)
    crop = cells_out[r0 : r0 + size, c0 : c0 + size].copy()
    frame = scene.grid.frame
    origin = (frame.origin_xy[0] + c0 * frame.resolution_m, frame.origin_xy[1] + r0 * frame.resolution_m)
    return Grid.from_cells(crop, frame.resolution_m, origin), (int(centre[0] - r0), int(centre[1] - c0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--map", default=str(SHARED / "amrl_GDC4.yaml"), help="building map YAML")
    ap.add_argument("--planner", default="nf", help="planner name")
    ap.add_argument("--repeat", type=int, default=50, help="timed decisions")
    args = ap.parse_args()
    scene = Scene(open_workspace(args.map, 0))
    grid, robot = internal_map(scene)
    rng = np.random.default_rng(0)
    spec = sample_episode(scene, EpisodeConfig(), rng)
    assert spec is not None
    prior = spec.prior(Scene(open_workspace(args.map, 0)))
    # A prior in the crop's frame: the prediction a few metres from the robot.
    from alcon.sim.prior import Drift, Prior

    xy = grid.cell_to_world(robot)
    drift = Drift((float(xy[0]) + 6, float(xy[1])), (1.0, 0.5), 0.0)
    prior = Prior(drift.moved_grid(grid), ((float(xy[0]) + 7, float(xy[1]) + 0.5),), (2.0,))
    dets = (Detection("desk", (float(xy[0]) + 3, float(xy[1]) + 2), (1.2, 0.6), "object", 0, 0),
            Detection("chair", (float(xy[0]) - 4, float(xy[1]) + 1), (0.5, 0.5), "object", 1, 0))
    rows, cols = grid.shape
    obs = Observation(grid, (slice(0, rows), slice(0, cols)), robot, (float(xy[0]), float(xy[1])), 0.0, dets,
                      ("toilet",), prior, 10, np.array([robot]), np.full(grid.shape, np.inf))
    import torch

    torch.set_num_threads(1)
    planner = make_planner(args.planner, truth=spec)
    planner.reset(obs, rng)
    times, plan_times = [], []
    for _ in range(args.repeat + 3):
        t0 = time.perf_counter()
        decision = Decision(obs, RobotModel())
        _ = decision.frontiers
        t1 = time.perf_counter()
        goal = planner.plan(decision)
        t2 = time.perf_counter()
        times.append((t2 - t0) * 1e3)
        plan_times.append((t2 - t1) * 1e3)
    times, plan_times = times[3:], plan_times[3:]
    known = int((grid.cells != UNKNOWN).sum())
    print(f"{args.planner}: median {statistics.median(times):.2f} ms (of which the planner's own rule "
          f"{statistics.median(plan_times):.2f} ms), p90 {np.percentile(times, 90):.2f} ms over "
          f"{args.repeat} decisions; map {rows}x{cols} cells, {known} known, {len(decision.frontiers)} frontiers; "
          f"goal {goal.subgoal} ({goal.reason})")


if __name__ == "__main__":
    main()
