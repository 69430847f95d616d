"""``alcon study``: the SPL-vs-K sweep and the prior-failure study (SPEC §11, §12; issue "beyond").

* ``k-sweep``: one benchmark over K ~ U[k_min, k_max] with every planner and ALCON under each
  w_ALC rule; SPL per K bin (0.5–1, 1–2, 2–4, 4–6 m) with bootstrap CIs, and w_ALC(K) per rule.
* ``prior-failure``: one benchmark per catastrophic-failure rate (default 0, 0.3, 0.6) on the
  same episodes' seeds; SPL against the rate with CIs, and each planner's loss relative to rate 0.

Both write ``report.md`` and PNG figures into ``--out``; each benchmark keeps its own
``summary.json`` and ``episodes.sqlite`` below it, so a study can be resumed like a benchmark.
"""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from alcon._io import atomic_write_bytes, atomic_write_text, ensure_writable_dir
from alcon.eval.benchmark import BenchmarkConfig, run_benchmark
from alcon.eval.figures import K_BINS_M, k_bin_table
from alcon.eval.report import results_table
from alcon.eval.store import EpisodeStore

FAILURE_RATES: tuple[float, ...] = (0.0, 0.3, 0.6)


def _rows(out: Path) -> list[dict[str, object]]:
    store = EpisodeStore(out / "episodes.sqlite")
    try:
        return store.rows()
    finally:
        store.close()


def _png(fig: Any, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    atomic_write_bytes(path, buf.getvalue())


def w_alc_curves(k_m: np.ndarray, sigma_on_m: float, sigma_alc_m: float) -> dict[str, np.ndarray]:
    """w_ALC(K) of each rule, with the shipped models' validation σ for inverse-variance."""
    from alcon.learning.fusion import FusionConfig

    return {rule: np.asarray(FusionConfig(rule=rule).w_alc(k_m, sigma_on_m, sigma_alc_m), dtype=float)  # type: ignore[arg-type]
            for rule in ("inverse-variance", "linear", "exp")}


def k_sweep(config: BenchmarkConfig) -> Path:
    """Run the K sweep; returns the path of its report."""
    out = ensure_writable_dir(config.out)
    summary = run_benchmark(replace(config, out=out / "benchmark"))
    rows = _rows(out / "benchmark")
    planners = list(config.planners)
    table = k_bin_table(planners, rows)
    lines = ["# alcon study k-sweep", "", results_table(summary), "", "## SPL per K bin (95% bootstrap CI)", "",
             "| planner | " + " | ".join(f"K {lo:g}–{hi:g} m" for lo, hi in K_BINS_M) + " |",
             "|---|" + "---|" * len(K_BINS_M)]
    for p in planners:
        cells = [f"{c['spl']:.3f} [{c['ci_lo']:.3f}, {c['ci_hi']:.3f}] (n={int(c['n'])})" for c in table[p]]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    figures = ["benchmark/spl_vs_k.png"]
    try:
        from alcon.learning.weights import SubgoalRegressor
        from matplotlib.figure import Figure

        s_on, s_alc = SubgoalRegressor("on").sigma_m, SubgoalRegressor("alc").sigma_m
        k = np.linspace(0.0, max(6.0, config.run.episode.k_max_m), 121)
        curves = w_alc_curves(k, s_on, s_alc)
        fig = Figure(figsize=(5.0, 3.2))
        ax = fig.add_subplot()
        for rule, w in curves.items():
            ax.plot(k, w, label=rule)
        ax.set_xlabel("K (m)")
        ax.set_ylabel("w_ALC")
        ax.set_ylim(0, 1.02)
        ax.set_title(f"w_ALC(K) per rule (σ_ON={s_on:.2f} m, σ_ALC={s_alc:.2f} m)", fontsize=9)
        ax.legend(fontsize=8, frameon=False)
        fig.tight_layout()
        _png(fig, out / "w_alc.png")
        figures.append("w_alc.png")
        centres = np.array([(lo + hi) / 2 for lo, hi in K_BINS_M])
        at = w_alc_curves(centres, s_on, s_alc)
        lines += ["", "## w_ALC at the bin centres", "", "| rule | " + " | ".join(f"K={c:g} m" for c in centres) + " |",
                  "|---|" + "---|" * len(centres)]
        lines += [f"| {rule} | " + " | ".join(f"{v:.3f}" for v in w) + " |" for rule, w in at.items()]
    except ImportError:
        pass
    lines += [""] + [f"![{f}]({f})" for f in figures] + [""]
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines))
    atomic_write_text(out / "k_sweep.json", json.dumps({"bins_m": K_BINS_M, "spl": table}, indent=1) + "\n")
    return report


def prior_failure(config: BenchmarkConfig, rates: Sequence[float] = FAILURE_RATES) -> Path:
    """Run one benchmark per failure rate; returns the path of the study's report."""
    out = ensure_writable_dir(config.out)
    results: dict[float, dict[str, Any]] = {}
    for rate in rates:
        run = replace(config.run, episode=replace(config.run.episode, prior_failure_rate=float(rate)))
        results[rate] = run_benchmark(replace(config, run=run, out=out / f"rate-{rate:g}"))
    planners = list(config.planners)
    lines = ["# alcon study prior-failure", "", "SPL (95% bootstrap CI) against the catastrophic prior-failure rate.", "",
             "| planner | " + " | ".join(f"rate {r:g}" for r in rates) + " | loss at the highest rate vs rate 0 |",
             "|---|" + "---|" * (len(rates) + 1)]
    for p in planners:
        cells = []
        for r in rates:
            s = results[r]["planners"][p]
            cells.append(f"{s['spl']:.3f} [{s['spl_ci95'][0]:.3f}, {s['spl_ci95'][1]:.3f}]")
        base, last = results[rates[0]]["planners"][p]["spl"], results[rates[-1]]["planners"][p]["spl"]
        loss = f"{(base - last) / base:+.1%}" if base else "n/a"
        lines.append(f"| {p} | " + " | ".join(cells) + f" | {loss} |")
    for r in rates:
        lines += ["", f"## rate {r:g}: paired differences", "", "| pair | ΔSPL | 95% CI |", "|---|---|---|"]
        for key, d in results[r]["paired"].items():
            lines.append(f"| {key} | {d['delta_spl']:+.3f} | [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}] |")
    try:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(5.5, 3.4))
        ax = fig.add_subplot()
        for p in planners:
            spl = [results[r]["planners"][p]["spl"] for r in rates]
            lo = [results[r]["planners"][p]["spl_ci95"][0] for r in rates]
            hi = [results[r]["planners"][p]["spl_ci95"][1] for r in rates]
            ax.plot(rates, spl, marker="o", label=p)
            ax.fill_between(rates, lo, hi, alpha=0.15)
        ax.set_xlabel("prior failure rate")
        ax.set_ylabel("SPL")
        ax.set_title("SPL against prior failure rate (95% bootstrap bands)", fontsize=9)
        ax.legend(fontsize=7, ncol=3, frameon=False)
        fig.tight_layout()
        _png(fig, out / "spl_vs_failure.png")
        lines += ["", "![SPL against prior failure rate](spl_vs_failure.png)"]
    except ImportError:
        pass
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines) + "\n")
    return report
