"""The ``alcon`` command line (SPEC §13). User mistakes print one line and exit with code 2."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from alcon import __version__
from alcon.errors import AlconError

DEFAULT_PROCEDURAL_HOMES = 16
DEFAULT_EPISODES = 20


def _add_benchmark(sub: argparse._SubParsersAction) -> None:
    from alcon.eval.planners import PLANNER_NAMES

    p = sub.add_parser("benchmark", help="run planners on identical LD-ALC episodes and report SPL with 95%% CIs",
                       description="Run planners on identical LD-ALC episodes; write summary.json, episodes.sqlite and report.md.")
    p.add_argument("--workspaces", nargs="+", metavar="PATH", default=None,
                   help=f"map YAML files or folders of them (default: {DEFAULT_PROCEDURAL_HOMES} procedural homes)")
    p.add_argument("--planners", default=",".join(PLANNER_NAMES), help="comma-separated planner names (default: all)")
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="number of episodes, each run by every planner")
    p.add_argument("--seed", type=int, default=0, help="benchmark seed: same seed, same episodes")
    p.add_argument("--k-min", type=float, default=0.5, metavar="M", help="lower bound of the prior uncertainty K (m)")
    p.add_argument("--k-max", type=float, default=6.0, metavar="M", help="upper bound of the prior uncertainty K (m)")
    p.add_argument("--prior-failure-rate", type=float, default=0.0, metavar="P", help="probability of a catastrophic prior failure")
    p.add_argument("--targets", type=int, default=1, metavar="N", help="candidate PVPs per episode; reaching any is success")
    p.add_argument("--backend", choices=("serial", "process", "ray"), default="serial", help="how episodes are run")
    p.add_argument("--workers", type=int, default=2, metavar="W", help="worker processes for the process and ray backends")
    p.add_argument("--address", default=None, metavar="ADDR", help="address of a running Ray cluster (ray backend)")
    p.add_argument("--no-furnish", action="store_true", help="do not add furniture to real maps")
    p.add_argument("--out", type=Path, default=Path("alcon-benchmark"), metavar="DIR", help="output folder (default: ./alcon-benchmark)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_benchmark)


def _benchmark(args: argparse.Namespace) -> int:
    from alcon.eval.benchmark import BenchmarkConfig, run_benchmark
    from alcon.eval.planners import parse_planners
    from alcon.eval.report import results_table
    from alcon.eval.runner import RunConfig
    from alcon.sim.episodes import EpisodeConfig
    from alcon.world.catalog import procedural_names

    if args.episodes < 1:
        raise AlconError(f"--episodes must be >= 1, got {args.episodes}")
    if args.workers < 1:
        raise AlconError(f"--workers must be >= 1, got {args.workers}")
    planners = parse_planners(args.planners)
    if args.workspaces:
        from alcon.world.loader import find_workspaces

        names = tuple(str(p) for p in find_workspaces(args.workspaces))
    else:
        names = tuple(procedural_names(DEFAULT_PROCEDURAL_HOMES))
    episode = EpisodeConfig(
        k_min_m=args.k_min, k_max_m=args.k_max, prior_failure_rate=args.prior_failure_rate, n_targets=args.targets
    )
    if not args.workspaces or args.no_furnish:
        furnish_seed = None if args.no_furnish else 0
    else:
        furnish_seed = 0
    config = BenchmarkConfig(
        run=RunConfig(names, args.seed, episode, furnish_seed), planners=planners, episodes=args.episodes,
        out=args.out, backend=args.backend, workers=args.workers, resume=args.resume,
        ray_address=args.address, progress=not args.quiet,
    )
    _check_workspaces(names, furnish_seed)
    summary = run_benchmark(config)
    print(results_table(summary))
    b = summary["budget"]
    print(f"budget: {b['decisions']} decisions or {b['path_m']} m per episode; results in {args.out}/")  # type: ignore[index]
    return 0


def _check_workspaces(names: Sequence[str], furnish_seed: int | None) -> None:
    """Open every workspace up front, so a bad map is refused before any output is written."""
    from alcon.world.catalog import open_workspace

    for name in names:
        open_workspace(name, furnish_seed)


def _add_train(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the RLP subgoal regressor f_ON or f_ALC on synthetic score maps",
                       description="Train f_ON or f_ALC (paper §RLP) and write .safetensors weights plus a JSON sidecar.")
    try:
        from alcon.learning.train import add_train_arguments, run_train
    except ImportError:
        p.set_defaults(func=lambda _a: (_ for _ in ()).throw(AlconError("training needs torch: pip install 'alcon[learn]'")))
        return
    add_train_arguments(p)
    p.set_defaults(func=run_train)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="alcon", description="Active loop closing as object-goal navigation (ALCON): simulator, planners, benchmark."
    )
    parser.add_argument("--version", action="version", version=f"alcon {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_benchmark(sub)
    _add_train(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except AlconError as err:
        print(f"alcon: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("alcon: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
