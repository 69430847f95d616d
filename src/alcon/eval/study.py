"""``alcon study``: the SPL-vs-K sweep and the prior-failure study (SPEC §11, §12; issue "beyond").

* ``k-sweep``: one benchmark over K ~ U[k_min, k_max] with every planner and ALCON under each
  w_ALC rule; SPL per K bin (:func:`alcon.eval.figures.k_bins_m` of the run's K range: 0.5–1, 1–2,
  2–4, 4–6 m by default) with bootstrap CIs, and w_ALC(K) of each rule of
  :data:`alcon.learning.fusion.RULES`, with the linear rule's K_max the run's k_max.
* ``prior-failure``: one benchmark per catastrophic-failure rate (default 0, 0.3, 0.6) on the
  same episodes' seeds; SPL against the rate with CIs, and each planner's loss relative to rate 0.

Both write ``report.md`` and PNG figures into ``--out``; each benchmark keeps its own
``summary.json`` and ``episodes.sqlite`` below it, so a study can be resumed like a benchmark.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import cast

import numpy as np
from numpy.typing import NDArray

from alcon._io import atomic_write_text, ensure_writable_dir
from alcon.eval.benchmark import BenchmarkConfig, run_benchmark
from alcon.eval.figures import k_bin_table, k_bins_m, save_png
from alcon.eval.report import results_table
from alcon.eval.rows import EpisodeRow
from alcon.eval.store import EpisodeStore
from alcon.eval.summary import Summary
from alcon.learning.fusion import RULES, FusionConfig, Rule

FAILURE_RATES: tuple[float, ...] = (0.0, 0.3, 0.6)


def _rows(out: Path) -> list[EpisodeRow]:
    store = EpisodeStore(out / "episodes.sqlite")
    try:
        return store.rows()
    finally:
        store.close()


def w_alc_curves(k_m: NDArray[np.float64], sigma_on_m: float, sigma_alc_m: float, k_max_m: float = 6.0) -> dict[str, NDArray[np.float64]]:
    """w_ALC(K) of each rule of :data:`~alcon.learning.fusion.RULES`, with the given σ for
    inverse-variance and ``k_max_m`` as the linear rule's K_max."""
    # RULES holds exactly the names of the Rule literal; FusionConfig refuses any other.
    return {rule: np.asarray(FusionConfig(rule=cast(Rule, rule), k_max_m=k_max_m).w_alc(k_m, sigma_on_m, sigma_alc_m), dtype=float)
            for rule in RULES}


def _w_alc_figure(path: Path, sigma_on_m: float, sigma_alc_m: float, k_max_m: float) -> None:
    """``w_alc.png``: w_ALC(K) per rule over [0, max(6 m, k_max)]; ImportError without matplotlib."""
    from matplotlib.figure import Figure

    k = np.linspace(0.0, max(6.0, k_max_m), 121)
    fig = Figure(figsize=(5.0, 3.2))
    ax = fig.add_subplot()
    for rule, w in w_alc_curves(k, sigma_on_m, sigma_alc_m, k_max_m).items():
        ax.plot(k, w, label=rule)
    ax.set_xlabel("K (m)")
    ax.set_ylabel("w_ALC")
    ax.set_ylim(0, 1.02)
    ax.set_title(f"w_ALC(K) per rule (σ_ON={sigma_on_m:.2f} m, σ_ALC={sigma_alc_m:.2f} m, K_max={k_max_m:g} m)", fontsize=9)
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    save_png(fig, path)


def k_sweep(config: BenchmarkConfig) -> Path:
    """Run the K sweep; returns the path of its report.

    ``k_sweep.json`` holds the bins (``bins_m``), SPL per planner and bin (``spl``) and, with the
    ``learn`` extra for the shipped σ, w_ALC per rule at the bin centres (``w_alc``).
    """
    out = ensure_writable_dir(config.out)
    summary = run_benchmark(replace(config, out=out / "benchmark"))
    rows = _rows(out / "benchmark")
    planners = list(config.planners)
    episode = config.run.episode
    bins = k_bins_m(episode.k_min_m, episode.k_max_m)
    table = k_bin_table(planners, rows, bins)
    lines = ["# alcon study k-sweep", "", results_table(summary), "", "## SPL per K bin (95% bootstrap CI)", "",
             "| planner | " + " | ".join(f"K {lo:g}–{hi:g} m" for lo, hi in bins) + " |",
             "|---|" + "---|" * len(bins)]
    for p in planners:
        cells = [f"{c['spl']:.3f} [{c['ci_lo']:.3f}, {c['ci_hi']:.3f}] (n={int(c['n'])})" for c in table[p]]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    figures = ["benchmark/spl_vs_k.png"]
    record: dict[str, object] = {"bins_m": bins, "spl": table}
    try:
        from alcon.learning.weights import SubgoalRegressor

        sigmas: tuple[float, float] | None = (SubgoalRegressor("on").sigma_m, SubgoalRegressor("alc").sigma_m)
    except ImportError:  # no torch: no shipped σ, so no inverse-variance curve to draw
        sigmas = None
    if sigmas is not None:
        s_on, s_alc = sigmas
        centres = np.array([(lo + hi) / 2 for lo, hi in bins])
        at = w_alc_curves(centres, s_on, s_alc, episode.k_max_m)
        lines += ["", "## w_ALC at the bin centres", "", "| rule | " + " | ".join(f"K={c:g} m" for c in centres) + " |",
                  "|---|" + "---|" * len(centres)]
        lines += [f"| {rule} | " + " | ".join(f"{v:.3f}" for v in w) + " |" for rule, w in at.items()]
        record["w_alc"] = {"k_m": centres.tolist(), **{rule: w.tolist() for rule, w in at.items()}}
        try:
            _w_alc_figure(out / "w_alc.png", s_on, s_alc, episode.k_max_m)
            figures.append("w_alc.png")
        except ImportError:
            pass
    lines += [""] + [f"![{f}]({f})" for f in figures] + [""]
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines))
    atomic_write_text(out / "k_sweep.json", json.dumps(record, indent=1) + "\n")
    return report


def prior_failure(config: BenchmarkConfig, rates: Sequence[float] = FAILURE_RATES) -> Path:
    """Run one benchmark per failure rate; returns the path of the study's report."""
    out = ensure_writable_dir(config.out)
    results: dict[float, Summary] = {}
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
        save_png(fig, out / "spl_vs_failure.png")
        lines += ["", "![SPL against prior failure rate](spl_vs_failure.png)"]
    except ImportError:
        pass
    report = out / "report.md"
    atomic_write_text(report, "\n".join(lines) + "\n")
    return report
