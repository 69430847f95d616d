"""Memory of a benchmark worker, and what a scene holds (issue 16, "Fast at scale", item 3).

``workers``: runs ``alcon benchmark`` with the process backend (no output folder kept) and prints the
wall time and the peak RSS of its largest worker (``getrusage(RUSAGE_CHILDREN)``: the largest
finished child; the pool's workers are this process's only children of size), for example on the
building floors, whose scenes fill a worker's byte-bounded scene cache
(:data:`alcon.eval.runner.SCENE_CACHE_BYTES`):

    python benchmarks/worker_memory.py workers --workspaces ../shared/data/workspaces/buildings \\
        --planners nf,alcon,alcon+ --episodes 20 --seed 19 --workers 2

``scenes``: per map, the time to prepare its scene (``Scene(open_workspace(...))``), to draw its
first episode (success regions and the goal field of its target), and the scene's memory by part
(:meth:`alcon.sim.scene.Scene.memory`) after that draw:

    python benchmarks/worker_memory.py scenes --workspaces ../shared/data/workspaces/buildings --match kth_
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np


def _workers(args: argparse.Namespace) -> None:
    from alcon.eval.benchmark import BenchmarkConfig, run_benchmark
    from alcon.eval.runner import RunConfig
    from alcon.planners.registry import parse_planners
    from alcon.world.loader import find_workspaces

    names = tuple(str(p) for p in find_workspaces(args.workspaces))
    with tempfile.TemporaryDirectory() as out:
        config = BenchmarkConfig(
            run=RunConfig(names, args.seed), planners=parse_planners(args.planners), episodes=args.episodes,
            out=Path(out), backend="process", workers=args.workers, progress=False,
        )
        t0 = time.perf_counter()
        run_benchmark(config)
        wall = time.perf_counter() - t0
    worker_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # KiB on Linux
    main_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{args.episodes} episodes x {len(config.planners)} planners on {len(names)} maps, "
          f"{args.workers} workers: {wall:.1f} s")
    print(f"peak RSS: largest worker {worker_mb:.0f} MiB, main process {main_mb:.0f} MiB")


def _scenes(args: argparse.Namespace) -> None:
    from alcon.eval import runner
    from alcon.sim.episodes import EpisodeConfig, sample_episode
    from alcon.sim.scene import Scene
    from alcon.world.catalog import open_workspace
    from alcon.world.loader import find_workspaces

    held = 0
    for path in find_workspaces(args.workspaces):
        name = str(path)
        if args.match not in Path(name).name:
            continue
        t0 = time.perf_counter()
        ws = open_workspace(name, 0)
        t1 = time.perf_counter()
        scene = Scene(ws)
        t2 = time.perf_counter()
        spec = sample_episode(scene, EpisodeConfig(), np.random.default_rng([args.seed, 0]))
        t3 = time.perf_counter()
        memory = getattr(scene, "memory", None)
        parts = memory() if memory is not None else {}
        total = sum(parts.values())
        held += total
        detail = ", ".join(f"{k} {v / 2**20:.1f}" for k, v in parts.items() if v >= 2**20 // 10)
        print(f"{Path(name).stem}: {ws.grid.shape[0]}x{ws.grid.shape[1]} cells, {len(ws.objects)} objects; "
              f"open {t1 - t0:.2f} s, scene {t2 - t1:.2f} s, first episode {t3 - t2:.2f} s"
              f"{'' if spec is not None else ' (none)'}; memory {total / 2**20:.1f} MiB ({detail})")
    budget = getattr(runner, "SCENE_CACHE_BYTES", None)
    print(f"all: {held / 2**20:.1f} MiB" + ("" if budget is None else f"; a process keeps {budget / 2**20:.0f} MiB of scenes"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="what", required=True)
    w = sub.add_parser("workers", help="peak RSS of a process-backend benchmark worker")
    w.add_argument("--workspaces", nargs="+", required=True, help="map YAML files or folders of them")
    w.add_argument("--planners", default="nf,alcon,alcon+")
    w.add_argument("--episodes", type=int, default=20)
    w.add_argument("--seed", type=int, default=19)
    w.add_argument("--workers", type=int, default=2)
    w.set_defaults(func=_workers)
    s = sub.add_parser("scenes", help="scene preparation time and memory per map")
    s.add_argument("--workspaces", nargs="+", required=True, help="map YAML files or folders of them")
    s.add_argument("--match", default="", help="only maps whose file name contains this")
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(func=_scenes)
    args = parser.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
