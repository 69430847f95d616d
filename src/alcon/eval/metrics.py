"""Episode metrics and bootstrap confidence intervals (SPEC §5, Anderson et al. 2018)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

BOOTSTRAP_RESAMPLES: int = 2000


def spl(success: bool, shortest_m: float, path_m: float) -> float:
    """Success weighted by path length: S·l / max(p, l)."""
    if not success:
        return 0.0
    return float(shortest_m / max(path_m, shortest_m)) if shortest_m > 0 else 1.0


def soft_spl(final_distance_m: float, shortest_m: float, path_m: float) -> float:
    """max(0, 1 − d_T/d_0) · l / max(p, l), with d_0 = l."""
    if shortest_m <= 0:
        return 1.0
    progress = max(0.0, 1.0 - final_distance_m / shortest_m)
    return float(progress * shortest_m / max(path_m, shortest_m))


def bootstrap_ci(values: ArrayLike, rng: np.random.Generator, level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean over episodes."""
    v = np.asarray(values, dtype=float)
    if len(v) == 0:
        return (float("nan"), float("nan"))
    means = v[rng.integers(0, len(v), size=(BOOTSTRAP_RESAMPLES, len(v)))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return (float(lo), float(hi))


def paired_delta(a: ArrayLike, b: ArrayLike, rng: np.random.Generator) -> tuple[float, tuple[float, float]]:
    """Mean of ``a − b`` over identical episodes and its paired bootstrap CI."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    return float(d.mean()) if len(d) else float("nan"), bootstrap_ci(d, rng)
