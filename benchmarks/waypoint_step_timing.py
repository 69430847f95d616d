"""Cost of ``WaypointPlanner.step`` on a fine map against the planner's own decision (issue: waypoint module).

A sequence of internal maps of a real office floor (``amrl_GDC4``, furnished), each a 48 m x 48 m
window (480 x 480 cells of 0.1 m), with the robot's pose, its view poses and its detections:

* ``--scenario explored``: a robot explores with the simulator's ``nf`` for ``--decisions``
  decisions from a start in the window's centre; the maps are what it has mapped (a few hundred m²);
* ``--scenario mapped``: the floor is known out to a geodesic radius growing from 12 m to 20 m
  from the window's centre over ``--decisions`` steps (walls next to the known floor included, as
  ``decision_timing.py`` has it), the robot at the centre taking a 360 degree scan at each step.

Each planner then replays that sequence:

* **decision @0.1 m**: the planner's decision as the benchmark times it, on the 0.1 m map:
  :class:`~alcon.planning.decision.Decision` + ``plan``, with the observation built beforehand
  (untimed); the views since the last decision are derived inside, as the simulator's observation
  has them, when the planner reads them (``alcon+`` does, ``nf`` does not);
* **step @0.05 m**: :meth:`alcon.WaypointPlanner.step` given the same map at 0.05 m (each cell as
  2 x 2 cells, and the prior map likewise), with the view poses given to ``observe`` beforehand:
  reading and resampling the map, deriving the views, the decision and the waypoint;

and, to split the costs, **step @0.1 m**: the module given the 0.1 m map. Medians over the
decisions after phase 1. Run on one core:

    taskset -c 0 python benchmarks/waypoint_step_timing.py [--planners nf,alcon+] [--decisions 40]
"""

from __future__ import annotations

import argparse
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import statistics  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from alcon.planners.episode import Step, run_protocol  # noqa: E402
from alcon.planners.registry import make_planner  # noqa: E402
from alcon.planners.waypoint import Candidate, ObjectDetection, WaypointPlanner  # noqa: E402
from alcon.planning.decision import Decision  # noqa: E402
from alcon.sim.detection import Detection  # noqa: E402
from alcon.sim.episodes import EpisodeConfig, sample_episode  # noqa: E402
from alcon.sim.observation import Observation  # noqa: E402
from alcon.sim.prior import Prior  # noqa: E402
from alcon.sim.robot import RobotModel  # noqa: E402
from alcon.sim.scene import Scene  # noqa: E402
from alcon.sim.simulation import Simulation  # noqa: E402
from alcon.sim.views import PendingViews, ViewRecord  # noqa: E402
from alcon.world.catalog import open_workspace  # noqa: E402
from alcon.world.grid import UNKNOWN, Grid  # noqa: E402
from alcon.world.map_io import RosMap, grid_to_rosmap  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "workspaces" / "buildings"
SIZE = 480
"""Cells of the 0.1 m window along each side: 48 m."""


@dataclass(frozen=True)
class State:
    """What the robot has at one decision, in the window's frame."""

    cells: np.ndarray
    pose: tuple[float, float, float]
    views: list[tuple[float, float, float]]
    detections: list[ObjectDetection]


def record(map_path: str, decisions: int, seed: int) -> tuple[list[State], Grid, list[Candidate]]:
    """Explore with ``nf`` and keep each decision's state, cropped to the window around the start."""
    scene = Scene(open_workspace(map_path, 0))
    config = EpisodeConfig(min_start_distance_m=25.0, max_start_distance_m=30.0, max_decisions=decisions, max_path_m=400.0)
    spec = sample_episode(scene, config, np.random.default_rng(seed))
    assert spec is not None, "no episode on this map"
    rows, cols = scene.grid.shape
    r0 = int(np.clip(spec.start_cell[0] - SIZE // 2, 0, max(rows - SIZE, 0)))
    c0 = int(np.clip(spec.start_cell[1] - SIZE // 2, 0, max(cols - SIZE, 0)))
    frame = scene.grid.frame
    origin = (frame.origin_xy[0] + c0 * frame.resolution_m, frame.origin_xy[1] + r0 * frame.resolution_m)
    window = (slice(r0, r0 + SIZE), slice(c0, c0 + SIZE))
    states: list[State] = []
    fed = [0]
    x0, y0 = origin
    inside = lambda p: x0 <= p[0] < x0 + SIZE * 0.1 and y0 <= p[1] < y0 + SIZE * 0.1  # noqa: E731

    def keep(step: Step) -> None:
        sim = step.sim
        if step.final or not inside(sim.world_xy):
            return
        views = [p for p in sim.view_poses[fed[0]:] if inside(p)]
        fed[0] = len(sim.view_poses)
        dets = [ObjectDetection(d.label, d.center_xy, d.size_xy, kind=d.kind, id=d.source_id)  # type: ignore[arg-type]
                for d in sim.detector.all]
        xy = sim.world_xy
        states.append(State(sim.internal.grid.cells[window].copy(), (float(xy[0]), float(xy[1]), sim.yaw_rad), views, dets))

    sim = Simulation(scene, spec, config, np.random.default_rng([seed, 0, 1]))
    run_protocol(sim, make_planner("nf"), np.random.default_rng([seed, 0, 2]), keep)
    prior = Grid.from_cells(sim.prior.grid.cells[window], 0.1, origin)
    candidates = [Candidate(x, y, t.label, t.k_m) for (x, y), t in zip(sim.prior.predictions_xy, spec.targets, strict=True)]
    return states, prior, candidates


def mapped(map_path: str, decisions: int, seed: int) -> tuple[list[State], Grid, list[Candidate]]:
    """The floor known out to a growing geodesic radius around the window's centre."""
    from scipy import ndimage

    scene = Scene(open_workspace(map_path, 0))
    rows, cols = scene.grid.shape
    cells = np.argwhere(scene.traversable)
    centre = cells[np.argmin(((cells - (rows // 2, cols // 2)) ** 2).sum(axis=1))]
    r0 = int(np.clip(centre[0] - SIZE // 2, 0, max(rows - SIZE, 0)))
    c0 = int(np.clip(centre[1] - SIZE // 2, 0, max(cols - SIZE, 0)))
    window = (slice(r0, r0 + SIZE), slice(c0, c0 + SIZE))
    frame = scene.grid.frame
    origin = (frame.origin_xy[0] + c0 * frame.resolution_m, frame.origin_xy[1] + r0 * frame.resolution_m)
    distance = scene.graph.field(centre[None, :], limit_m=20.0).distance_m
    xy = scene.grid.cell_to_world(centre)
    pose = (float(xy[0]), float(xy[1]), 0.0)
    states = []
    for k in range(decisions):
        radius_m = 12.0 + 8.0 * k / max(decisions - 1, 1)
        known = ndimage.binary_dilation(distance <= radius_m, iterations=3)
        grid_cells = np.where(known, scene.grid.cells, UNKNOWN).astype(np.uint8)[window].copy()
        views = [(pose[0], pose[1], 2 * np.pi * v / 9) for v in range(9)]
        states.append(State(grid_cells, pose, views, []))
    rng = np.random.default_rng(seed)
    prior = Grid.from_cells(scene.grid.cells[window].copy(), 0.1, origin)
    angle = rng.uniform(-np.pi, np.pi)
    candidates = [Candidate(pose[0] + 8.0 * float(np.cos(angle)), pose[1] + 8.0 * float(np.sin(angle)), "toilet", 3.0)]
    return states, prior, candidates


def fine(grid: Grid) -> RosMap:
    """The map given at 0.05 m: each 0.1 m cell as 2 x 2 cells."""
    cells = np.repeat(np.repeat(grid.cells, 2, axis=0), 2, axis=1)
    return grid_to_rosmap(Grid.from_cells(cells, grid.resolution_m / 2, grid.frame.origin_xy))


class Direct:
    """The planner's decision (Decision + plan) on each 0.1 m state; observations built untimed."""

    def __init__(self, name: str, prior_grid: Grid, candidates: list[Candidate]):
        self.robot = RobotModel()
        self.planner = make_planner(name, robot=self.robot)
        self.rng = np.random.default_rng(0)
        self.prior = Prior(prior_grid, tuple((c.x, c.y) for c in candidates),
                           tuple(float(c.k_m or 0.0) for c in candidates))
        self.labels = tuple(c.label for c in candidates)
        self.views = ViewRecord((SIZE, SIZE), 0.1, self.robot)
        self.internal = Grid.from_cells(np.full((SIZE, SIZE), UNKNOWN, np.uint8), 0.1, prior_grid.frame.origin_xy)
        self.k = 0

    def __call__(self, s: State) -> float:
        internal = self.internal
        internal.cells[:] = s.cells
        for p in [*s.views, s.pose]:
            c = internal.world_to_cell(p[:2])
            self.views.add((int(c[0]), int(c[1])), p[2])
        known = np.argwhere(internal.cells != UNKNOWN)
        lo, hi = known.min(axis=0), known.max(axis=0)
        window = (slice(max(0, lo[0] - 2), min(SIZE, hi[0] + 3)), slice(max(0, lo[1] - 2), min(SIZE, hi[1] + 3)))
        cell = internal.world_to_cell(s.pose[:2])
        dets = tuple(Detection(d.label, d.center_xy, d.size_xy, d.kind, int(d.id or 0), 0) for d in s.detections)
        obs = Observation(internal, window, (int(cell[0]), int(cell[1])), s.pose[:2], s.pose[2], dets, self.labels, self.prior,
                          self.k, self.views.visited_cells, PendingViews(self.views, internal.cells))
        if self.k == 0:
            self.planner.reset(obs, self.rng)
        self.k += 1
        t0 = time.perf_counter()
        self.planner.plan(Decision(obs, self.robot))
        return (time.perf_counter() - t0) * 1e3


class Module:
    """``WaypointPlanner.step`` on each state given at 0.1 m / ``factor`` (the map conversion untimed)."""

    def __init__(self, name: str, prior_grid: Grid, candidates: list[Candidate], factor: int):
        self.factor = factor
        self.wp = WaypointPlanner(name, seed=0)
        self.wp.start(grid_to_rosmap(prior_grid) if factor == 1 else fine(prior_grid), candidates)
        self.origin = prior_grid.frame.origin_xy

    def __call__(self, s: State) -> float:
        grid = Grid.from_cells(s.cells, 0.1, self.origin)
        internal = grid_to_rosmap(grid) if self.factor == 1 else fine(grid)
        for p in s.views:
            self.wp.observe(p)
        t0 = time.perf_counter()
        self.wp.step(internal, s.pose, s.detections)
        return (time.perf_counter() - t0) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--map", default=str(SHARED / "amrl_GDC4.yaml"), help="building map YAML")
    ap.add_argument("--planners", default="nf,alcon+", help="comma-separated planner names")
    ap.add_argument("--scenario", choices=("explored", "mapped"), default="explored", help="how the maps are made (see above)")
    ap.add_argument("--decisions", type=int, default=40, help="decisions (maps) in the sequence")
    ap.add_argument("--seed", type=int, default=1, help="seed of the recorded episode")
    args = ap.parse_args()
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    make = record if args.scenario == "explored" else mapped
    states, prior_grid, candidates = make(args.map, args.decisions, args.seed)
    skip = EpisodeConfig().rf_decisions  # phase 1's decisions are the random-frontier planner's in a run
    known = [int((s.cells != UNKNOWN).sum()) for s in states]
    print(f"{args.scenario}: {len(states)} decisions on a {SIZE} x {SIZE}-cell (48 m) window of {Path(args.map).name}; "
          f"known cells {known[0]} .. {known[-1]}; timed from decision {skip}")
    print("| planner | decision @0.1 m (ms) | step @0.1 m (ms) | step @0.05 m (ms) | step @0.05 / decision @0.1 |")
    print("|---|---|---|---|---|")
    for name in args.planners.split(","):
        # The three replay the states in lockstep, so that a busy machine slows them alike.
        runs = (Direct(name, prior_grid, candidates), Module(name, prior_grid, candidates, 1), Module(name, prior_grid, candidates, 2))
        times: list[list[float]] = [[], [], []]
        for s in states:
            for run, out in zip(runs, times, strict=True):
                out.append(run(s))
        d, s1, s2 = (statistics.median(t[skip:]) for t in times)
        print(f"| {name} | {d:.1f} | {s1:.1f} | {s2:.1f} | {s2 / d:.2f} |", flush=True)


if __name__ == "__main__":
    main()
