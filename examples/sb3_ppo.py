"""Train Stable-Baselines3 PPO on the LD-ALC Gymnasium env, then score it on benchmark episodes.

    pip install 'alcon[gym]' stable-baselines3
    python examples/sb3_ppo.py --timesteps 2000 --episodes 10

Training draws episodes from procedural homes ``procedural:1000`` on, which the benchmark never
uses. Evaluation replays benchmark episodes ``0 … N-1`` of ``--seed`` on the benchmark's default
16 homes (those of ``alcon benchmark --seed S``): the env takes phase 1 with the benchmark's own
random-frontier draws and the policy decides from then on, so its SPL compares with the ``rf``
planner's on the same episodes, which is printed beside it.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import torch
from stable_baselines3 import PPO

import alcon  # registers alcon/LDALC-v0
from alcon.errors import AlconError
from alcon.eval.runner import RunConfig, episode_spec, run_episode
from alcon.world.catalog import procedural_names

BENCHMARK_HOMES = 16
"""Homes of ``alcon benchmark`` without ``--workspaces``: ``procedural:0`` … ``procedural:15``."""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=2000, help="PPO training steps, one subgoal decision each")
    p.add_argument("--episodes", type=int, default=10, help="benchmark episodes to evaluate on")
    p.add_argument("--seed", type=int, default=0, help="benchmark seed of the evaluation episodes")
    p.add_argument("--homes", type=int, default=50, help="procedural training homes")
    p.add_argument("--window-cells", type=int, default=64, help="side of the observation window (cells of 0.1 m)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (the nets are small; more threads rarely help)")
    p.add_argument("--score-map", default="none", choices=["none", "auto", "tfp"], help="TFP score map channel ('none' is fastest)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    env_kwargs = {"window_cells": args.window_cells, "rf_warmup": True, "score_map": args.score_map}

    print(f"alcon {alcon.__version__}: PPO for {args.timesteps} steps on {args.homes} procedural homes")
    train = gym.make("alcon/LDALC-v0", workspaces=procedural_names(args.homes, 1000), **env_kwargs)
    model = PPO("MultiInputPolicy", train, n_steps=min(256, args.timesteps), batch_size=64, seed=args.seed, device="cpu", verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    print(f"trained in {time.perf_counter() - t0:.0f} s")

    run = RunConfig(tuple(procedural_names(BENCHMARK_HOMES)), seed=args.seed)
    test = gym.make("alcon/LDALC-v0", workspaces=run.workspaces, **env_kwargs)
    ppo: list[tuple[float, bool]] = []
    rf: list[tuple[float, bool]] = []
    for i in range(args.episodes):
        try:
            obs, info = test.reset(options={"benchmark": (run, i)})
        except AlconError as err:  # skipped by the benchmark, or over within phase 1: nothing to decide
            print(f"episode {i}: {err}")
            continue
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _reward, terminated, truncated, info = test.step(action)
            done = terminated or truncated
        spec = episode_spec(run, i)
        assert spec is not None  # the env replayed it
        row = run_episode(run, spec, "rf")
        ppo.append((info["spl"], info["success"]))
        rf.append((row.spl, bool(row.success)))
        end = "success" if info["success"] else "stopped" if info["stopped"] else "budget"
        print(
            f"episode {i} ({info['workspace']}, l = {info['shortest_m']:.1f} m): ppo SPL {info['spl']:.3f} "
            f"({end}, {info['decisions']} decisions, {info['path_m']:.1f} m); rf SPL {row.spl:.3f}"
        )
    for name, results in (("ppo", ppo), ("rf", rf)):
        if results:
            print(
                f"{name}: mean SPL {statistics.mean(s for s, _ in results):.3f}, "
                f"success {statistics.mean(float(ok) for _, ok in results):.2f} over {len(results)} episodes"
            )


if __name__ == "__main__":
    main()
