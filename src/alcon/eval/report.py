"""``report.md``: the results table, the step budget and the paired deltas (SPEC §13)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from alcon._io import atomic_write_text
from alcon.eval.rows import EpisodeRow
from alcon.eval.summary import Summary


def results_table(summary: Summary) -> str:
    """A Markdown table of every planner's metrics."""
    lines = [
        "| planner | n | SPL | SPL 95% CI | success | SoftSPL | DTG (m) | path (m) | decisions | decision ms (median) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in summary["planners"].items():
        lo, hi = s["spl_ci95"]
        lines.append(
            f"| {name} | {s['n']} | {s['spl']:.3f} | [{lo:.3f}, {hi:.3f}] | {s['success_rate']:.3f} | "
            f"{s['soft_spl']:.3f} | {s['dtg_m']:.2f} | {s['path_m']:.1f} | {s['decisions']:.1f} | {s['decision_ms_median']:.2f} |"
        )
    return "\n".join(lines)


def paired_table(summary: Summary) -> str:
    """A Markdown table of every pair's paired SPL difference."""
    lines = ["| pair | ΔSPL | paired 95% CI | n |", "|---|---|---|---|"]
    for key, p in summary["paired"].items():
        lo, hi = p["ci95"]
        lines.append(f"| {key} | {p['delta_spl']:+.3f} | [{lo:+.3f}, {hi:+.3f}] | {p['n']} |")
    return "\n".join(lines)


def write_report(out: Path, summary: Summary, rows: Sequence[EpisodeRow]) -> Path:
    """Write ``report.md`` (and figures, when matplotlib is installed) into ``out``."""
    budget = summary["budget"]
    k_lo, k_hi = summary["k_range_m"]
    n_ws = len(summary["workspaces"])
    figures: list[tuple[str, str]] = []
    try:
        from alcon.eval.figures import write_benchmark_figures

        figures = write_benchmark_figures(out, summary, rows)
    except ImportError:
        pass
    parts = [
        "# alcon benchmark",
        "",
        f"alcon {summary['alcon_version']}, seed {summary['seed']}, {summary['episodes']} episodes on {n_ws} workspace(s), "
        f"K ~ U[{k_lo}, {k_hi}] m, prior failure rate {summary['prior_failure_rate']}, {summary['n_targets']} target(s) per episode.",
        "",
        f"**Budget:** at most {budget['decisions']} subgoal decisions or {budget['path_m']} m of path per episode; "
        f"the first {summary['rf_decisions']} decisions use RF for every planner.",
        "",
        "## Results",
        "",
        results_table(summary),
        "",
        "## Paired differences (same episodes)",
        "",
        paired_table(summary),
        "",
    ]
    for title, name in figures:
        parts += [f"## {title}", "", f"![{title}]({name})", ""]
    path = out / "report.md"
    atomic_write_text(path, "\n".join(parts))
    return path
