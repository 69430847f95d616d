"""The loop test: benchmark episodes played through ``roscore`` by ``alcon ros`` and ``alcon ros-sim``
give the benchmark's own rows (every field but the decision time)."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from ros_harness import NO_ROSPY, Ros, alcon_command

pytest.importorskip("rospy", reason=NO_ROSPY)

from alcon.eval.benchmark import BenchmarkConfig, run_benchmark
from alcon.eval.rows import EpisodeRow
from alcon.eval.runner import RunConfig
from alcon.eval.store import EpisodeStore

WORKSPACE, SEED, EPISODES = "procedural:3", 0, 5
SEMANTIC = all(importlib.util.find_spec(m) is not None for m in ("torch", "sentence_transformers"))
PLANNERS = ("nf", "alcon+") if SEMANTIC else ("nf",)


def benchmark_rows(out: Path) -> dict[tuple[int, str], EpisodeRow]:
    """``alcon benchmark``'s rows for the episodes (its API: the CLI takes no ``procedural:N`` names)."""
    run_benchmark(BenchmarkConfig(RunConfig((WORKSPACE,), SEED), PLANNERS, EPISODES, out, progress=False))
    store = EpisodeStore(out / "episodes.sqlite")
    try:
        return {(r.episode, r.planner): r for r in store.rows()}
    finally:
        store.close()


def play_all(ros: Ros, planner: str, out: Path) -> tuple[dict[tuple[int, str], EpisodeRow], list[float]]:
    """The episodes with ``planner``, one ``alcon ros-sim`` each, against a node of its own namespace."""
    ns = "/loop_" + planner.replace("+", "_plus")
    node = ros.node(ns=ns)
    rows: dict[tuple[int, str], EpisodeRow] = {}
    wall_s: list[float] = []
    for episode in range(EPISODES):
        path = out / f"{planner}-{episode}.json"
        t0 = time.perf_counter()
        sim = ros.run([*alcon_command(), "ros-sim", "--workspace", WORKSPACE, "--seed", str(SEED), "--episode", str(episode),
                       "--planner", planner, "--out", str(path)], ns)
        assert sim.finish(120.0) == 0, "\n".join(sim.lines + ["--- node:"] + node.lines)
        wall_s.append(time.perf_counter() - t0)
        rows[(episode, planner)] = EpisodeRow(**json.loads(path.read_text()))
    assert node.alive
    # ROS orders no messages across topics, so a task may overtake its latched prior map; the node
    # says so and starts the task when the map arrives (ros-sim waits for that): not a fault here.
    said = [line for line in node.lines
            if line.startswith(("[WARN]", "[ERROR]")) and "arrived before any prior map" not in line]
    assert not said, "\n".join(said)
    return rows, wall_s


@pytest.mark.slow
def test_episodes_over_ros_are_the_benchmarks(ros: Ros, tmp_path: Path) -> None:
    with ThreadPoolExecutor(len(PLANNERS) + 1) as pool:  # the planners side by side, and the benchmark
        played = [pool.submit(play_all, ros, planner, tmp_path) for planner in PLANNERS]
        bench = pool.submit(benchmark_rows, tmp_path / "bench")
        over_ros: dict[tuple[int, str], EpisodeRow] = {}
        wall_s: list[float] = []
        for f in played:
            rows, times = f.result()
            over_ros.update(rows)
            wall_s += times
        direct = bench.result()
    assert set(direct) == set(over_ros)
    for key, row in direct.items():
        got = over_ros[key]
        assert (got.success, got.spl) == (row.success, row.spl), key
        assert dataclasses.replace(got, decision_ms_median=0.0) == dataclasses.replace(row, decision_ms_median=0.0), key
    print(f"\n{len(over_ros)} episodes over ROS, every row the benchmark's; ros-sim wall time per episode "
          f"{min(wall_s):.2f}..{max(wall_s):.2f} s")
