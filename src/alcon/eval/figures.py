"""The benchmark's PNG figures for ``report.md`` (SPEC §13, §11 "SPL-vs-K curve").

- ``spl_bar.png``: mean SPL per planner, with the 95% bootstrap CI of ``summary.json`` as whiskers.
- ``spl_vs_k.png``: mean SPL per planner in bins of the prior uncertainty K (0.5–1, 1–2, 2–4 and
  4–6 m; an episode's K is that of its first candidate, ``k_m``), with a 95% percentile-bootstrap
  band per planner and bin (:func:`alcon.eval.metrics.bootstrap_ci`, one fixed stream per planner
  and bin, so the figure is a pure function of the rows). Episodes with K outside the bins are left
  out; empty bins leave a gap.

Matplotlib is used through its object API (``Figure`` + the Agg canvas), so no global backend is
switched. Without the ``viz`` extra, :func:`write_benchmark_figures` raises :class:`ImportError`
(with the install hint), which :func:`alcon.eval.report.write_report` takes as "no figures".
Files are rendered in memory and written atomically.
"""

from __future__ import annotations

import io
import math
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alcon._extras import require
from alcon._io import atomic_write_bytes
from alcon.errors import AlconError
from alcon.eval.metrics import bootstrap_ci

K_BINS_M: tuple[tuple[float, float], ...] = ((0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 6.0))
"""Bins of K for ``spl_vs_k.png``: [lo, hi), the last one closed."""
DPI: int = 120


def _matplotlib() -> tuple[Any, Any]:
    """``(Figure, FigureCanvasAgg)``; ImportError with the install hint when matplotlib is missing."""
    try:
        figure = require("matplotlib.figure", "viz")
        agg = require("matplotlib.backends.backend_agg", "viz")
    except AlconError as err:
        raise ImportError(str(err)) from None
    return figure.Figure, agg.FigureCanvasAgg


def _stream(*key: str) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32("|".join(key).encode()))


def _save(fig: Any, canvas_cls: Any, path: Path) -> None:
    canvas_cls(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    atomic_write_bytes(path, buf.getvalue())


def k_bin_table(
    planners: Sequence[str], rows: Sequence[dict[str, object]], bins: Sequence[tuple[float, float]] = K_BINS_M
) -> dict[str, list[dict[str, float]]]:
    """Per planner, per K bin: ``n``, mean ``spl`` and its 95% CI ``lo``/``hi`` (NaN when empty)."""
    out: dict[str, list[dict[str, float]]] = {}
    last = len(bins) - 1
    for p in planners:
        mine = [r for r in rows if r["planner"] == p]
        k = np.array([float(r["k_m"]) for r in mine], dtype=float)  # type: ignore[arg-type]
        spl = np.array([float(r["spl"]) for r in mine], dtype=float)  # type: ignore[arg-type]
        cells = []
        for i, (lo, hi) in enumerate(bins):
            sel = (k >= lo) & ((k <= hi) if i == last else (k < hi))
            values = spl[sel]
            ci = bootstrap_ci(values, _stream("spl_vs_k", p, f"{lo:g}-{hi:g}"))
            cells.append(
                {"lo_m": lo, "hi_m": hi, "n": float(len(values)), "spl": float(values.mean()) if len(values) else math.nan, "ci_lo": ci[0], "ci_hi": ci[1]}
            )
        out[p] = cells
    return out


def _caption(summary: dict[str, object]) -> str:
    budget = summary.get("budget", {})
    n = summary.get("episodes", "?")
    ws = len(summary.get("workspaces", []) or [])  # type: ignore[arg-type]
    rate = summary.get("prior_failure_rate", 0.0)
    text = f"{n} episodes on {ws} workspace(s), prior failure rate {rate}"
    if isinstance(budget, dict) and budget:
        text += f"; budget {budget.get('decisions')} decisions or {budget.get('path_m')} m"
    return text


def spl_bar(out: Path, summary: dict[str, object]) -> Path:
    """``spl_bar.png``: SPL per planner with 95% CI whiskers."""
    figure_cls, canvas_cls = _matplotlib()
    planners: dict[str, dict[str, Any]] = summary["planners"]  # type: ignore[assignment]
    names = list(planners)
    spl = np.array([float(planners[p]["spl"]) for p in names], dtype=float)
    ci = np.array([[float(v) for v in planners[p]["spl_ci95"]] for p in names], dtype=float).reshape(-1, 2)
    fig = figure_cls(figsize=(max(4.0, 0.8 * len(names) + 2.0), 3.6))
    ax = fig.add_subplot()
    x = np.arange(len(names))
    heights = np.nan_to_num(spl, nan=0.0)
    lower = np.where(np.isfinite(ci[:, 0]), np.maximum(heights - ci[:, 0], 0.0), 0.0)
    upper = np.where(np.isfinite(ci[:, 1]), np.maximum(ci[:, 1] - heights, 0.0), 0.0)
    ax.bar(x, heights, color="#4C72B0", width=0.6)
    ax.errorbar(x, heights, yerr=np.vstack([lower, upper]), fmt="none", ecolor="black", capsize=4, linewidth=1)
    for xi, h, up, n in zip(x, heights, upper, (planners[p].get("n", 0) for p in names)):
        ax.text(xi, h + up + 0.01, f"{h:.2f} (n={n})", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(x, names)
    ax.set_ylabel("SPL")
    top = float(np.nanmax(np.concatenate([heights, ci[:, 1][np.isfinite(ci[:, 1])], [0.1]])))
    ax.set_ylim(0.0, min(1.05, top * 1.25 + 0.05))
    ax.set_title("SPL by planner (95% bootstrap CI)", fontsize=10)
    fig.text(0.5, 0.01, _caption(summary), ha="center", fontsize=7, color="#555555")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path = out / "spl_bar.png"
    _save(fig, canvas_cls, path)
    return path


def band_ylim(bands: Sequence[NDArray[np.float64]], margin: float = 0.05) -> tuple[float, float]:
    """SPL axis limits that hold every band edge with ``margin`` to spare, within [0, 1.05]:
    planners differ by a few hundredths, which a 0–1 axis flattens."""
    finite = np.concatenate([np.ravel(b) for b in bands]) if len(bands) else np.zeros(0)
    finite = finite[np.isfinite(finite)]
    if not len(finite):
        return 0.0, 1.05
    return max(0.0, float(finite.min()) - margin), min(1.05, float(finite.max()) + margin)


def spl_vs_k(out: Path, summary: dict[str, object], rows: Sequence[dict[str, object]]) -> Path:
    """``spl_vs_k.png``: SPL against K, one line and CI band per planner."""
    figure_cls, canvas_cls = _matplotlib()
    names = list(summary["planners"])  # type: ignore[arg-type]
    table = k_bin_table(names, rows)
    fig = figure_cls(figsize=(7.5, 3.8))
    ax = fig.add_subplot()
    x = np.arange(len(K_BINS_M))
    bands: list[NDArray[np.float64]] = []
    cmap = ["#4C72B0", "#DD8452", "#55A868", "#C44E52", "#8172B3", "#937860", "#DA8BC3", "#8C8C8C", "#CCB974", "#64B5CD"]
    for i, p in enumerate(names):
        cells = table[p]
        mean = np.array([c["spl"] for c in cells])
        lo = np.array([c["ci_lo"] for c in cells])
        hi = np.array([c["ci_hi"] for c in cells])
        colour = cmap[i % len(cmap)]
        ax.plot(x, mean, marker="o", color=colour, label=p, linewidth=1.5)
        ax.fill_between(x, lo, hi, color=colour, alpha=0.15, linewidth=0)
        bands += [lo, hi]
    counts = [int(max(c["n"] for c in (table[p][j] for p in names))) if names else 0 for j in range(len(K_BINS_M))]
    ax.set_xticks(x, [f"{lo:g}–{hi:g}\nn={n}" for (lo, hi), n in zip(K_BINS_M, counts)])
    ax.set_xlabel("prior uncertainty K (m)")
    ax.set_ylabel("SPL")
    ax.set_ylim(*band_ylim(bands))
    ax.grid(axis="y", alpha=0.3)
    ax.set_title("SPL against K (95% bootstrap bands)", fontsize=10)
    if names:
        ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    fig.text(0.5, 0.01, _caption(summary), ha="center", fontsize=7, color="#555555")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path = out / "spl_vs_k.png"
    _save(fig, canvas_cls, path)
    return path


def write_benchmark_figures(out: Path, summary: dict[str, object], rows: list[dict[str, object]]) -> list[tuple[str, str]]:
    """Write the figures into ``out``; return ``(title, file name)`` pairs for ``report.md``."""
    out = Path(out)
    spl_bar(out, summary)
    spl_vs_k(out, summary, rows)
    return [("SPL by planner", "spl_bar.png"), ("SPL against K", "spl_vs_k.png")]
