"""Decision time against the explored area on the largest KTH floor (issue: fast at scale).

Plays long episodes (a larger decision and path budget than the benchmark's, so the robot maps
much of the floor) and records, per decision, the known cells of the internal map and the
decision's time. The claim to check: the cost grows with the explored area, not with the map.
Writes ``decision_vs_known.csv`` and ``decision_vs_known.png`` to ``--out`` and prints the median
time per band of known cells. Run on one core:

  taskset -c 0 python benchmarks/decision_vs_known.py --planners nf,alcon,alcon+ --episodes 4
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from alcon.eval.runner import RunConfig, episode_spec, scene_for
from alcon.planners.episode import Step, run_protocol
from alcon.planners.registry import make_planner
from alcon.sim.episodes import EpisodeConfig
from alcon.sim.simulation import Simulation
from alcon.world.geodesic import GridGraph
from alcon.world.grid import UNKNOWN

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "workspaces" / "buildings"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--map", default=str(SHARED / "kth_50015847.yaml"), help="floor map YAML (default: the largest KTH floor)")
    ap.add_argument("--planners", default="nf,alcon,alcon+", help="comma-separated planner names")
    ap.add_argument("--episodes", type=int, default=4, help="episodes per planner")
    ap.add_argument("--seed", type=int, default=7, help="run seed")
    ap.add_argument("--max-decisions", type=int, default=150, help="decision budget per episode")
    ap.add_argument("--out", default="decision_vs_known", help="output folder")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    episode = replace(EpisodeConfig(), max_decisions=args.max_decisions, max_path_m=10.0 * args.max_decisions)
    run = RunConfig((args.map,), seed=args.seed, episode=episode)
    scene = scene_for(args.map, run.furnish_seed, run.robot)
    GridGraph.build(np.ones((2, 2), bool), 0.1).field([[0, 0]])  # load the compiled kernels first
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[tuple[str, int, int, float]] = []
    for planner in args.planners.split(","):
        for e in range(args.episodes):
            spec = episode_spec(run, e)
            if spec is None:
                continue
            sim = Simulation(scene, spec, run.episode, np.random.default_rng([spec.seed, spec.episode, 1]))
            known: list[int] = []

            def trace(step: Step, known: list[int] = known) -> None:
                if not step.final:
                    known.append(int(np.count_nonzero(step.decision.obs.internal.cells != UNKNOWN)))

            instance = make_planner(planner, truth=spec, episode=run.episode, furnish_seed=run.furnish_seed)
            times_ms = run_protocol(sim, instance, np.random.default_rng([spec.seed, spec.episode, 2]), trace)
            rows += [(planner, e, k, t) for k, t in zip(known, times_ms, strict=True)]
    with open(out / "decision_vs_known.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["planner", "episode", "known_cells", "decision_ms"])
        w.writerows(rows)
    map_cells = scene.grid.shape[0] * scene.grid.shape[1]
    edges = np.linspace(0, max(r[2] for r in rows) + 1, 6)
    print(f"map {scene.grid.shape[0]}x{scene.grid.shape[1]} = {map_cells} cells; median decision ms by known cells:")
    print("planner  " + "  ".join(f"{int(a):>7}-{int(b):<7}" for a, b in zip(edges[:-1], edges[1:], strict=True)))
    for planner in args.planners.split(","):
        cells = []
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            band = [t for p, _, k, t in rows if p == planner and a <= k < b]
            cells.append(f"{statistics.median(band):>7.2f} (n={len(band):<3})" if band else " " * 15)
        print(f"{planner:<8} " + " ".join(cells))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for planner in args.planners.split(","):
        k = [r[2] for r in rows if r[0] == planner]
        t = [r[3] for r in rows if r[0] == planner]
        ax.scatter(k, t, s=6, alpha=0.6, label=planner)
    ax.set_xlabel("known cells of the internal map")
    ax.set_ylabel("decision time (ms)")
    ax.set_title(f"{Path(args.map).stem}: {map_cells / 1e6:.1f} M cells")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "decision_vs_known.png", dpi=120)
    print(f"wrote {out / 'decision_vs_known.csv'} and {out / 'decision_vs_known.png'}")


if __name__ == "__main__":
    main()
