"""``summary.json`` from the episode rows (SPEC §13).

Everything here is a pure function of the rows, so a resumed run and an uninterrupted one give
the same summary (up to the wall-clock field ``decision_ms_median``).

The TypedDicts below describe ``summary.json`` exactly as :func:`alcon.eval.benchmark.run_benchmark`
writes it: SPEC §13's keys plus ``n_targets``, ``rf_decisions``, ``furnish``, ``skipped_episodes``
and ``calibration`` in the header, ``n`` per pair, and ``sets``: the same planner and pair blocks
per workspace set (:func:`workspace_set`: the folder of a map YAML, or ``procedural``), beside the
pooled ones. In memory an undefined metric (a planner without episodes) is NaN; the file has
``null`` there.
"""

from __future__ import annotations

import itertools
import statistics
import zlib
from collections.abc import Sequence
from pathlib import PurePath
from typing import TypedDict

import numpy as np

from alcon.eval.metrics import bootstrap_ci, paired_delta
from alcon.eval.rows import EpisodeRow


class Budget(TypedDict):
    """The per-episode budget."""

    decisions: int
    path_m: float


class Furnish(TypedDict):
    """Whether real maps were furnished, and with which seed."""

    enabled: bool
    seed: int | None


class CalibrationInfo(TypedDict):
    """The w_ALC calibration the run's calibrated planners read (SPEC §11)."""

    used_by: list[str]
    """The run's planners that read it (``alcon``, ``alcon:inverse-variance``)."""
    file: str
    """Where it was read from."""
    sha256: str | None
    """Its hash; None when it was not usable."""
    fallback: bool
    """Whether those planners ran the ``linear`` rule instead."""
    problem: str | None
    """Why it was not usable, or None."""


class SummaryHeader(TypedDict):
    """The run's settings: everything of ``summary.json`` but the results."""

    alcon_version: str
    seed: int
    episodes: int
    budget: Budget
    workspaces: list[str]
    k_range_m: list[float]
    """[k_min, k_max] of K ~ U[k_min, k_max]."""
    prior_failure_rate: float
    n_targets: int
    rf_decisions: int
    furnish: Furnish
    skipped_episodes: int
    calibration: CalibrationInfo


class PlannerSummary(TypedDict):
    """One planner's means over its episodes."""

    n: int
    spl: float
    spl_ci95: list[float]
    """[lo, hi] of the percentile bootstrap."""
    success_rate: float
    soft_spl: float
    dtg_m: float
    path_m: float
    decisions: float
    decision_ms_median: float
    """Median over episodes of each episode's median decision time."""


class PairedSummary(TypedDict):
    """``a-b``: mean SPL difference on the episodes both planners ran."""

    delta_spl: float
    ci95: list[float]
    """[lo, hi] of the paired bootstrap."""
    n: int


class SetSummary(TypedDict):
    """One workspace set's block: the pooled block's planners and pairs on its episodes alone."""

    episodes: int
    """Episodes of the set with at least one row."""
    planners: dict[str, PlannerSummary]
    paired: dict[str, PairedSummary]


class Summary(SummaryHeader):
    """``summary.json``."""

    planners: dict[str, PlannerSummary]
    paired: dict[str, PairedSummary]
    sets: dict[str, SetSummary]
    """Per workspace set, in the order of the header's ``workspaces``."""


PROCEDURAL_SET = "procedural"


def workspace_set(workspace: str) -> str:
    """The set of a row's workspace: ``procedural`` for ``procedural:<seed>``, else the name of the
    map YAML's folder (``apartments`` for ``…/apartments/r2v_….yaml``; ``.`` for a bare file name)."""
    if workspace.startswith(f"{PROCEDURAL_SET}:"):
        return PROCEDURAL_SET
    return PurePath(workspace).parent.name or "."


def _stream(*key: str) -> np.random.Generator:
    """A bootstrap stream that depends only on what is being resampled."""
    return np.random.default_rng(zlib.crc32("|".join(key).encode()))


def planner_summary(name: str, rows: Sequence[EpisodeRow], scope: str = "") -> PlannerSummary:
    """Means of ``rows`` (one planner's) and the bootstrap CI of SPL; NaN without rows.

    ``scope`` names the block (empty for the pooled one), so each block's bootstrap has its own stream.
    """
    lo, hi = bootstrap_ci([r.spl for r in rows], _stream(*(("spl", name, scope) if scope else ("spl", name))))

    def mean(values: list[float]) -> float:
        return float(np.mean(values)) if rows else float("nan")

    return {
        "n": len(rows),
        "spl": mean([r.spl for r in rows]),
        "spl_ci95": [lo, hi],
        "success_rate": mean([float(r.success) for r in rows]),
        "soft_spl": mean([r.soft_spl for r in rows]),
        "dtg_m": mean([r.dtg_m for r in rows]),
        "path_m": mean([r.path_m for r in rows]),
        "decisions": mean([float(r.decisions) for r in rows]),
        "decision_ms_median": float(statistics.median(r.decision_ms_median for r in rows)) if rows else float("nan"),
    }


def paired_summary(planners: Sequence[str], rows: Sequence[EpisodeRow], scope: str = "") -> dict[str, PairedSummary]:
    """``"a-b"`` for every pair with ``a`` listed after ``b``, on the episodes both ran.

    ``scope`` names the block (empty for the pooled one), so each block's bootstrap has its own stream.
    """
    by = {p: {r.episode: r.spl for r in rows if r.planner == p} for p in planners}
    out: dict[str, PairedSummary] = {}
    for b, a in itertools.combinations(planners, 2):
        common = sorted(set(by[a]) & set(by[b]))
        key = ("pair", a, b, scope) if scope else ("pair", a, b)
        delta, (lo, hi) = paired_delta([by[a][e] for e in common], [by[b][e] for e in common], _stream(*key))
        out[f"{a}-{b}"] = {"delta_spl": delta, "ci95": [lo, hi], "n": len(common)}
    return out


def set_names(workspaces: Sequence[str], rows: Sequence[EpisodeRow]) -> list[str]:
    """The workspace sets, in the order of ``workspaces`` and then of any other row's workspace."""
    return list(dict.fromkeys(workspace_set(w) for w in [*workspaces, *(r.workspace for r in rows)]))


def set_summary(name: str, planners: Sequence[str], rows: Sequence[EpisodeRow]) -> SetSummary:
    """The planner and pair blocks of the rows of workspace set ``name``."""
    mine = [r for r in rows if workspace_set(r.workspace) == name]
    return {
        "episodes": len({r.episode for r in mine}),
        "planners": {p: planner_summary(p, [r for r in mine if r.planner == p], scope=name) for p in planners},
        "paired": paired_summary(planners, mine, scope=name),
    }


def build_summary(header: SummaryHeader, planners: Sequence[str], rows: Sequence[EpisodeRow]) -> Summary:
    """``header`` plus every planner's summary and every pair's, in the order of ``planners``,
    pooled and per workspace set."""
    return {
        **header,
        "planners": {p: planner_summary(p, [r for r in rows if r.planner == p]) for p in planners},
        "paired": paired_summary(planners, rows),
        "sets": {s: set_summary(s, planners, rows) for s in set_names(header["workspaces"], rows)},
    }
