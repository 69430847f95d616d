"""The benchmark's PNG figures for ``report.md`` (SPEC §13, §11 "SPL-vs-K curve").

- ``spl_bar.png``: mean SPL per planner over all episodes and over the phase-2 ones (those not
  decided in phase 1, SPEC §5), with the 95% bootstrap CIs of ``summary.json`` as whiskers.
- ``spl_vs_k.png``: mean SPL per planner in bins of the prior uncertainty K (:func:`k_bins_m` of
  the run's K range, ``k_range_m``: 0.5–1, 1–2, 2–4 and 4–6 m for the default 0.5–6 m; an episode's
  K is that of its first candidate, ``k_m``), with a 95% percentile-bootstrap band per planner and
  bin (:func:`alcon.eval.metrics.bootstrap_ci`, one fixed stream per planner and bin, so the figure
  is a pure function of the rows). Episodes with K outside the bins are left out; empty bins leave
  a gap.

Matplotlib is used through its object API (``Figure`` + the Agg canvas), so no global backend is
switched. Without the ``viz`` extra, :func:`write_benchmark_figures` raises :class:`ImportError`
(with the install hint), which :func:`alcon.eval.report.write_report` takes as "no figures".
Files are rendered in memory and written atomically (:func:`save_png`, also used by
:mod:`alcon.eval.study`).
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
from alcon.eval.rows import EpisodeRow
from alcon.eval.summary import Summary

DPI: int = 120


def k_bins_m(k_min_m: float, k_max_m: float) -> tuple[tuple[float, float], ...]:
    """Bins of K over [k_min, k_max]: [lo, hi), the last one closed.

    The edges are k_min, every power of two from 1 m (1, 2, 4, 8, ...) strictly between k_min and
    k_max, and k_max; the default 0.5–6 m gives 0.5–1, 1–2, 2–4, 4–6. Then the first bin, and then
    the last, is merged into its neighbour when it is narrower than half of it and there are more
    than two bins, so that no sliver of the range (say 8–8.2 m) gets a bin of its own.
    k_min = k_max gives the one bin [k, k].
    """
    edges = [float(k_min_m)]
    e = 1.0
    while e < k_max_m:
        if e > k_min_m:
            edges.append(e)
        e *= 2.0
    edges.append(float(k_max_m))
    if len(edges) > 3 and edges[1] - edges[0] < (edges[2] - edges[1]) / 2:
        del edges[1]
    if len(edges) > 3 and edges[-1] - edges[-2] < (edges[-2] - edges[-3]) / 2:
        del edges[-2]
    return tuple(zip(edges[:-1], edges[1:], strict=True))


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


def save_png(fig: Any, path: Path) -> None:
    """Render a matplotlib ``Figure`` on the Agg canvas and write it to ``path`` atomically."""
    _, canvas_cls = _matplotlib()
    canvas_cls(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    atomic_write_bytes(path, buf.getvalue())


def k_bin_table(
    planners: Sequence[str], rows: Sequence[EpisodeRow], bins: Sequence[tuple[float, float]]
) -> dict[str, list[dict[str, float]]]:
    """Per planner, per K bin: ``lo_m``/``hi_m``, ``n``, mean ``spl`` and its 95% CI ``ci_lo``/``ci_hi``
    (NaN when empty)."""
    out: dict[str, list[dict[str, float]]] = {}
    last = len(bins) - 1
    for p in planners:
        mine = [r for r in rows if r.planner == p]
        k = np.array([r.k_m for r in mine], dtype=float)
        spl = np.array([r.spl for r in mine], dtype=float)
        cells = []
        for i, (lo, hi) in enumerate(bins):
            sel = (k >= lo) & ((k <= hi) if i == last else (k < hi))
            values = spl[sel]
            ci = bootstrap_ci(values, _stream("spl_vs_k", p, f"{lo:g}-{hi:g}"))
            mean = float(values.mean()) if len(values) else math.nan
            cells.append({"lo_m": lo, "hi_m": hi, "n": float(len(values)), "spl": mean, "ci_lo": ci[0], "ci_hi": ci[1]})
        out[p] = cells
    return out


def _caption(summary: Summary) -> str:
    budget = summary["budget"]
    return (
        f"{summary['episodes']} episodes on {len(summary['workspaces'])} workspace(s), prior failure rate "
        f"{summary['prior_failure_rate']}; budget {budget['decisions']} decisions or {budget['path_m']} m"
    )


def spl_bar(out: Path, summary: Summary) -> Path:
    """``spl_bar.png``: SPL per planner with 95% CI whiskers, over all episodes and, beside it, over
    the episodes not decided in phase 1 (SPEC §5)."""
    figure_cls, _ = _matplotlib()
    names = list(summary["planners"])
    phase2 = summary["phase2"]
    groups = [(f"all {phase2['episodes'] + summary['decided_in_phase1']} episodes", summary["planners"], "#4C72B0"),
              (f"phase 2 ({phase2['episodes']} episodes)", phase2["planners"], "#DD8452")]
    fig = figure_cls(figsize=(max(4.0, 1.1 * len(names) + 2.0), 3.8))
    ax = fig.add_subplot()
    x = np.arange(len(names))
    width = 0.38
    tops = [0.1]
    for g, (label, planners, colour) in enumerate(groups):
        spl = np.array([float(planners[p]["spl"]) for p in names], dtype=float)
        ci = np.array([[float(v) for v in planners[p]["spl_ci95"]] for p in names], dtype=float).reshape(-1, 2)
        heights = np.nan_to_num(spl, nan=0.0)
        lower = np.where(np.isfinite(ci[:, 0]), np.maximum(heights - ci[:, 0], 0.0), 0.0)
        upper = np.where(np.isfinite(ci[:, 1]), np.maximum(ci[:, 1] - heights, 0.0), 0.0)
        xs = x + (g - 0.5) * width
        ax.bar(xs, heights, color=colour, width=width, label=label)
        ax.errorbar(xs, heights, yerr=np.vstack([lower, upper]), fmt="none", ecolor="black", capsize=3, linewidth=1)
        for xi, h, up in zip(xs, heights, upper, strict=True):
            ax.text(xi, h + up + 0.01, f"{h:.2f}", ha="center", va="bottom", fontsize=6)
        tops += [float(v) for v in heights + upper]
    ax.set_xticks(x, names)
    ax.set_ylabel("SPL")
    ax.set_ylim(0.0, min(1.05, max(tops) * 1.25 + 0.05))
    ax.legend(fontsize=7, frameon=False, loc="upper left")
    ax.set_title(f"SPL by planner (95% bootstrap CI)\nphase 2: without the {summary['decided_in_phase1']} episodes "
                 "decided in phase 1", fontsize=9)
    fig.text(0.5, 0.01, _caption(summary), ha="center", fontsize=7, color="#555555")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path = out / "spl_bar.png"
    save_png(fig, path)
    return path


def band_ylim(bands: Sequence[NDArray[np.float64]], margin: float = 0.05) -> tuple[float, float]:
    """SPL axis limits that hold every band edge with ``margin`` to spare, within [0, 1.05]:
    planners differ by a few hundredths, which a 0–1 axis flattens."""
    finite = np.concatenate([np.ravel(b) for b in bands]) if len(bands) else np.zeros(0)
    finite = finite[np.isfinite(finite)]
    if not len(finite):
        return 0.0, 1.05
    return max(0.0, float(finite.min()) - margin), min(1.05, float(finite.max()) + margin)


def spl_vs_k(out: Path, summary: Summary, rows: Sequence[EpisodeRow]) -> Path:
    """``spl_vs_k.png``: SPL against K in the bins of the summary's K range, one line and CI band per planner."""
    figure_cls, _ = _matplotlib()
    names = list(summary["planners"])
    bins = k_bins_m(*summary["k_range_m"])
    table = k_bin_table(names, rows, bins)
    fig = figure_cls(figsize=(7.5, 3.8))
    ax = fig.add_subplot()
    x = np.arange(len(bins))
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
    counts = [int(max(c["n"] for c in (table[p][j] for p in names))) if names else 0 for j in range(len(bins))]
    ax.set_xticks(x, [f"{lo:g}–{hi:g}\nn={n}" for (lo, hi), n in zip(bins, counts, strict=True)])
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
    save_png(fig, path)
    return path


def write_benchmark_figures(out: Path, summary: Summary, rows: Sequence[EpisodeRow]) -> list[tuple[str, str]]:
    """Write the figures into ``out``; return ``(title, file name)`` pairs for ``report.md``."""
    out = Path(out)
    spl_bar(out, summary)
    spl_vs_k(out, summary, rows)
    return [("SPL by planner, all episodes and phase 2", "spl_bar.png"), ("SPL against K", "spl_vs_k.png")]


def alcon_vs_k(
    path: Path,
    table: dict[str, list[dict[str, float]]],
    bins: Sequence[tuple[float, float]],
    k_m: NDArray[np.float64],
    w_alc: NDArray[np.float64],
    w_label: str,
) -> Path:
    """Default ALCON beside ALC and ON (SPEC §11): above, SPL per K bin with 95% bands of the
    :func:`k_bin_table` ``table`` (planners ``on``, ``alc``, ``alcon``, as present), plotted at the
    bin centres; below, the w_ALC(K) that ALCON ran, with ALC's w = 1 and ON's w = 0."""
    figure_cls, _ = _matplotlib()
    fig = figure_cls(figsize=(6.0, 5.2))
    top, bottom = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    centres = np.array([(lo + hi) / 2 for lo, hi in bins])
    colours = {"on": "#4C72B0", "alc": "#C44E52", "alcon": "black"}
    bands: list[NDArray[np.float64]] = []
    for p, cells in table.items():
        colour = colours.get(p, "#8C8C8C")
        mean = np.array([c["spl"] for c in cells])
        lo = np.array([c["ci_lo"] for c in cells])
        hi = np.array([c["ci_hi"] for c in cells])
        top.plot(centres, mean, marker="o", color=colour, label=p, linewidth=2.0 if p == "alcon" else 1.3)
        top.fill_between(centres, lo, hi, color=colour, alpha=0.12, linewidth=0)
        bands += [lo, hi]
    top.set_ylabel("SPL")
    top.set_ylim(*band_ylim(bands))
    top.grid(alpha=0.3)
    top.legend(fontsize=8, frameon=False)
    top.set_title("Default ALCON beside ALC and ON (95% bootstrap bands)", fontsize=10)
    bottom.plot(k_m, w_alc, color="black", linewidth=2.0, label=w_label)
    bottom.axhline(1.0, color=colours["alc"], linestyle="--", linewidth=1, label="alc (w = 1)")
    bottom.axhline(0.0, color=colours["on"], linestyle="--", linewidth=1, label="on (w = 0)")
    for edge_m, _ in bins[1:]:
        bottom.axvline(edge_m, color="#cccccc", linewidth=0.8)
        top.axvline(edge_m, color="#cccccc", linewidth=0.8)
    bottom.set_ylim(-0.05, 1.08)
    bottom.set_xlabel("prior uncertainty K (m)")
    bottom.set_ylabel("w_ALC")
    bottom.legend(fontsize=7, frameon=False, loc="lower left")
    fig.tight_layout()
    save_png(fig, path)
    return path
