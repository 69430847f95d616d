"""A planner in a file of its own (docs/planners.md): the frontier on the way to the predicted PVP.

As a plugin: ``alcon benchmark --planner-module examples/my_planner.py --planners rf,nf,my-planner``.
As a script: ``python examples/my_planner.py --episodes 4 --out DIR`` runs the same benchmark from
Python, ``--backend process`` included.
"""

from __future__ import annotations

import numpy as np

from alcon.planners.base import NOTHING, Choice, Planner
from alcon.planning.decision import Decision, Subgoal


class TowardPrediction(Planner):
    """The frontier cluster minimising the geodesic distance to it plus its straight-line distance
    to the nearest predicted PVP, the oracle's rule on the prior's predictions instead of the truth."""

    name = "my-planner"

    def choose(self, decision: Decision) -> Choice:
        frontiers = decision.frontiers  # reachable clusters; goals are cells of the internal map
        if not frontiers:
            return NOTHING
        obs = decision.obs
        goals_xy = obs.internal.cell_to_world(np.array([f.goal for f in frontiers]))  # cells -> metres
        predictions_xy = np.asarray(obs.prior.predictions_xy)  # metres, one per candidate PVP
        to_pvp_m = np.linalg.norm(goals_xy[:, None, :] - predictions_xy[None, :, :], axis=-1).min(axis=1)
        cost_m = np.array([f.distance_m for f in frontiers]) + to_pvp_m  # geodesic + straight line
        k = int(np.argmin(cost_m))
        return Choice(Subgoal.at(frontiers[k].goal), points_xy={"p": (float(goals_xy[k, 0]), float(goals_xy[k, 1]))})


if __name__ == "__main__":  # the benchmark from Python; worker processes import this file as a plugin
    import argparse
    from pathlib import Path

    from alcon.eval.benchmark import BenchmarkConfig, run_benchmark
    from alcon.eval.runner import RunConfig
    from alcon.world.catalog import procedural_names

    parser = argparse.ArgumentParser(description="my-planner against rf and nf on procedural homes")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--backend", choices=("serial", "process", "ray"), default="process")
    parser.add_argument("--out", type=Path, default=Path("my-planner-benchmark"))
    args = parser.parse_args()
    run = RunConfig(tuple(procedural_names(4)), seed=0, plugins=(__file__,))
    summary = run_benchmark(BenchmarkConfig(run, ("rf", "nf", "my-planner"), args.episodes, args.out,
                                            backend=args.backend, workers=2, progress=False))
    for name, block in summary["planners"].items():
        print(f"{name}: SPL {block['spl']:.3f}, success {block['success_rate']:.2f}")
