"""``summary.json`` from the episode rows (SPEC §13).

Everything here is a pure function of the rows, so a resumed run and an uninterrupted one give
the same summary (up to the wall-clock field ``decision_ms_median``).
"""

from __future__ import annotations

import itertools
import statistics
import zlib
from collections.abc import Sequence

import numpy as np

from alcon.eval.metrics import bootstrap_ci, paired_delta


def _stream(*key: str) -> np.random.Generator:
    """A bootstrap stream that depends only on what is being resampled."""
    return np.random.default_rng(zlib.crc32("|".join(key).encode()))


def planner_summary(name: str, rows: Sequence[dict[str, object]]) -> dict[str, object]:
    spl = [float(r["spl"]) for r in rows]  # type: ignore[arg-type]
    lo, hi = bootstrap_ci(spl, _stream("spl", name))
    mean = lambda key: float(np.mean([float(r[key]) for r in rows])) if rows else float("nan")  # type: ignore[arg-type]  # noqa: E731
    return {
        "n": len(rows),
        "spl": mean("spl"),
        "spl_ci95": [lo, hi],
        "success_rate": mean("success"),
        "soft_spl": mean("soft_spl"),
        "dtg_m": mean("dtg_m"),
        "path_m": mean("path_m"),
        "decisions": mean("decisions"),
        "decision_ms_median": float(statistics.median(float(r["decision_ms_median"]) for r in rows)) if rows else float("nan"),  # type: ignore[arg-type]
    }


def paired_summary(planners: Sequence[str], rows: Sequence[dict[str, object]]) -> dict[str, dict[str, object]]:
    """``"a-b"`` for every pair with ``a`` listed after ``b``, on the episodes both ran."""
    by = {p: {int(r["episode"]): float(r["spl"]) for r in rows if r["planner"] == p} for p in planners}  # type: ignore[arg-type]
    out: dict[str, dict[str, object]] = {}
    for b, a in itertools.combinations(planners, 2):
        common = sorted(set(by[a]) & set(by[b]))
        delta, (lo, hi) = paired_delta([by[a][e] for e in common], [by[b][e] for e in common], _stream("pair", a, b))
        out[f"{a}-{b}"] = {"delta_spl": delta, "ci95": [lo, hi], "n": len(common)}
    return out


def build_summary(header: dict[str, object], planners: Sequence[str], rows: Sequence[dict[str, object]]) -> dict[str, object]:
    return {
        **header,
        "planners": {p: planner_summary(p, [r for r in rows if r["planner"] == p]) for p in planners},
        "paired": paired_summary(planners, rows),
    }
