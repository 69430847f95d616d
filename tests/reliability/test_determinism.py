"""Determinism: one seed, one set of ``episodes.sqlite`` rows, whatever the process or backend.

Episode ``i`` draws from ``default_rng([seed, i])`` and each planner run from its own sub-streams
(:mod:`alcon.eval.runner`), so the rows must not depend on which process runs a job, in which
order jobs finish, or what earlier runs left in the per-process caches. The one field excluded is
``decision_ms_median``: it is wall-clock time, which no seed fixes.
"""

from __future__ import annotations

import importlib.util
import json
import sqlite3
from pathlib import Path
from typing import Any

import pytest

from alcon.cli import main

# The maps and the timing filter of the crash-safety test, loaded by path (any pytest import mode).
_spec = importlib.util.spec_from_file_location("_reliability_resume", Path(__file__).with_name("test_resume.py"))
assert _spec is not None and _spec.loader is not None
_resume = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_resume)
without_timing, workspaces = _resume.without_timing, _resume.workspaces

PLANNERS = "rf,nf,oracle"
EPISODES = 5


def args(maps: list[Path], out: Path, backend: str, seed: int = 3) -> list[str]:
    return [
        "benchmark", "--workspaces", *map(str, maps), "--planners", PLANNERS, "--episodes", str(EPISODES),
        "--seed", str(seed), "--out", str(out), "--backend", backend, "--workers", "2", "--quiet",
    ]


def contents(out: Path) -> dict[str, Any]:
    """Every table of episodes.sqlite, rows sorted, timing dropped; plus summary.json without timing."""
    with sqlite3.connect(f"file:{out / 'episodes.sqlite'}?mode=ro", uri=True) as db:
        db.row_factory = sqlite3.Row
        episodes = [without_timing(dict(r)) for r in db.execute("SELECT * FROM episodes ORDER BY episode, planner")]
        meta = {r["key"]: r["value"] for r in db.execute("SELECT key, value FROM run")}
    return {"episodes": episodes, "run": meta, "summary": without_timing(json.loads((out / "summary.json").read_text()))}


@pytest.mark.slow
def test_same_seed_same_rows_across_runs_and_backends(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    maps = workspaces(tmp_path)

    # Serial, in this process.
    assert main(args(maps, tmp_path / "serial-1", "serial")) == 0
    reference = contents(tmp_path / "serial-1")
    assert len(reference["episodes"]) == EPISODES * len(PLANNERS.split(","))

    # Again: this run starts from the scene and goal-field caches the first one filled.
    assert main(args(maps, tmp_path / "serial-2", "serial")) == 0
    assert contents(tmp_path / "serial-2") == reference, "a second serial run differs from the first"

    # Two spawned workers (fresh interpreters, cold caches); jobs finish in any order.
    assert main(args(maps, tmp_path / "process", "process")) == 0
    assert contents(tmp_path / "process") == reference, "the process backend differs from the serial one"
    capsys.readouterr()


def test_another_seed_gives_other_episodes(tmp_path: Path) -> None:
    """The comparison above is not vacuous: the seed does move the episodes."""
    from alcon.eval.runner import RunConfig, episode_spec

    names = tuple(map(str, workspaces(tmp_path)))
    a = [episode_spec(RunConfig(names, 3, furnish_seed=0), e) for e in range(3)]
    b = [episode_spec(RunConfig(names, 4, furnish_seed=0), e) for e in range(3)]
    again = [episode_spec(RunConfig(names, 3, furnish_seed=0), e) for e in range(3)]
    assert a == again
    assert a != b
