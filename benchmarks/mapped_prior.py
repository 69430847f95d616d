"""The mapped prior on plain workspaces, measured (issue 22, SPEC §4.1).

Over N episodes of ``alcon.eval.runner.episode_spec`` with ``EpisodeConfig(prior_model="mapped")``
(no planner runs), it reports

* the share of episodes whose predicted PVP lies within K of the true PVP (``pvp_error_m <= k_m``),
  pooled and per workspace set, with a 95% Wilson interval (the issue asks for 0.90-0.99), beside
  the share the linearised covariance predicts and the median roundness of its ellipses;
* the mean ``pvp_error_m`` (and K) per bin of L, the travel from the PVP to the start: it must
  grow with L;
* the histogram of K in 1 m bins and K's quantiles;
* on building floors, the time to make an episode's mapped prior: the traversal draw (the same
  call ``episode_spec`` makes, redone on the episode's prior stream and checked equal to the
  spec's) and the prior grid (``spec.prior(scene).grid``, cast and integrated); the target is
  at most 0.5 s per episode, judged on this process's CPU time (wall time is printed too, and
  grows when other processes share the cores).

Serial, one process (the timings are per episode, as a benchmark worker makes them):

    python benchmarks/mapped_prior.py --episodes 1000 --seed 22 --out /tmp/mapped_prior

``--out`` writes ``mapped_prior.csv`` (one line per episode) and, with matplotlib,
``mapped_prior.png`` (K's histogram and the error against L).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from alcon.eval.runner import RunConfig, episode_spec, scene_for
from alcon.eval.summary import workspace_set
from alcon.sim.episodes import PRIOR_STREAM, EpisodeConfig, EpisodeSpec
from alcon.sim.mapped_prior import draw_traversal
from alcon.sim.odometry import pvp_covariance
from alcon.sim.scene import Scene
from alcon.world.catalog import procedural_names
from alcon.world.loader import find_workspaces

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "workspaces"
DEFAULT_SETS = ("buildings", "apartments")
L_EDGES_M = (30.0, 54.0, 78.0, 102.0, 126.0, 150.0)
"""Bins of L (m): five equal bins of SPEC §4.1's U[30, 150]."""
K_QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
TIME_TARGET_S = 0.5


@dataclass(frozen=True)
class Measured:
    """One episode's mapped prior."""

    episode: int
    workspace: str
    set: str
    travel_m: float
    k_m: float
    pvp_error_m: float
    route_error_m: float
    """|predicted PVP − the route's true PVP pose|: the error the covariance describes (the true PVP
    is a cell centre of the true map; the route's pose a planning cell's)."""
    gaussian_share: float
    """The mass of the linearised Gaussian N(0, Σ_xy) within K: the share the covariance predicts."""
    sd_ratio: float
    """Minor over major standard deviation of Σ_xy (1: round; 0: a line)."""
    draw_s: float
    """Wall seconds of the traversal draw."""
    grid_s: float
    """Wall seconds of the prior grid."""
    draw_cpu_s: float
    """CPU seconds of this process for the draw (robust to other processes on a shared machine)."""
    grid_cpu_s: float
    """CPU seconds of this process for the grid."""


def _default_workspaces() -> list[str]:
    present = [str(SHARED / s) for s in DEFAULT_SETS if (SHARED / s).is_dir()]
    return present or list(procedural_names(16))


def _names(paths: list[str]) -> tuple[str, ...]:
    plain = [p for p in paths if not p.startswith("procedural:")]
    return tuple(p for p in paths if p.startswith("procedural:")) + tuple(str(p) for p in find_workspaces(plain) if plain)


def _redraw_s(scene: Scene, spec: EpisodeSpec, config: EpisodeConfig) -> tuple[float, float]:
    """Wall and CPU seconds of the traversal draw ``episode_spec`` made for ``spec``, redone on its prior stream."""
    assert spec.traversal is not None
    rng = np.random.default_rng([spec.seed, spec.episode, PRIOR_STREAM])
    args = (np.array([t.pvp_cell for t in spec.targets]), np.array([t.target_xy for t in spec.targets]), np.array(spec.start_cell))
    t0, c0 = time.perf_counter(), time.process_time()
    again = draw_traversal(scene.graph, scene.grid.frame, *args, config.mapped, rng)
    took = time.perf_counter() - t0, time.process_time() - c0
    if again != spec.traversal:
        raise SystemExit(f"episode {spec.episode}: the redrawn traversal differs from the spec's; the timing would not be its draw")
    return took


def measure(run: RunConfig, episode: int) -> Measured | None:
    t0, c0 = time.perf_counter(), time.process_time()
    spec = episode_spec(run, episode)
    spec_s, spec_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    if spec is None or spec.traversal is None:
        return None
    scene = scene_for(spec.workspace, run.furnish_seed, run.robot)
    if scene.workspace.trajectory is None:
        draw_s, draw_cpu_s = _redraw_s(scene, spec, run.episode)
    else:  # a log episode draws its targets, PVPs and start from the prior stream too: time the whole draw
        draw_s, draw_cpu_s = spec_s, spec_cpu_s
    t0, c0 = time.perf_counter(), time.process_time()
    spec.prior(scene).grid  # noqa: B018 - made on first access, the cost a planner's first decision pays
    grid_s, grid_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    tv, t = spec.traversal, spec.targets[0]
    pose = tv.true_poses[tv.pvp_indices[0]]
    route_error = math.hypot(t.pred_xy[0] - pose[0], t.pred_xy[1] - pose[1])
    cov_xy = pvp_covariance(np.asarray(tv.true_poses), tv.pvp_indices[0], run.episode.mapped.odometry)[:2, :2]
    minor, major = np.sqrt(np.maximum(np.linalg.eigvalsh(cov_xy), 0.0))
    return Measured(episode, spec.workspace, workspace_set(spec.workspace), tv.travel_m, t.k_m, spec.pvp_error_m, route_error,
                    gaussian_share_within(cov_xy, t.k_m), float(minor / major) if major > 0 else 1.0,
                    draw_s, grid_s, draw_cpu_s, grid_cpu_s)


def gaussian_share_within(covariance_xy: np.ndarray, radius_m: float, nodes: int = 2001) -> float:
    """P(|e| <= radius) for e ~ N(0, Σ) in 2-D: along the major axis, the minor axis's mass in
    the chord, integrated by the trapezoid rule (exact to about 1e-6 with the default nodes)."""
    minor, major = np.sqrt(np.maximum(np.linalg.eigvalsh(covariance_xy), 0.0))
    if major == 0.0:
        return 1.0
    z = np.linspace(-radius_m / major, radius_m / major, nodes)
    half_chord = np.sqrt(np.maximum(radius_m**2 - (major * z) ** 2, 0.0))
    inner = np.ones_like(z) if minor == 0.0 else np.array([math.erf(h / (minor * math.sqrt(2.0))) for h in half_chord])
    density = np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
    return float(np.trapezoid(inner * density, z))


def wilson(hits: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95% Wilson score interval of a share."""
    if n == 0:
        return math.nan, math.nan
    p = hits / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def _share_line(name: str, rows: list[Measured], error: str = "pvp_error_m") -> str:
    hits = sum(getattr(r, error) <= r.k_m for r in rows)
    lo, hi = wilson(hits, len(rows))
    predicted = statistics.fmean(r.gaussian_share for r in rows)
    ratio = statistics.median(r.sd_ratio for r in rows)
    return f"{name:<12} {len(rows):>5} {hits / len(rows):>7.3f}  [{lo:.3f}, {hi:.3f}] {predicted:>10.3f} {ratio:>12.2f}"


def report(rows: list[Measured]) -> dict[str, bool]:
    """Print the tables; whether each of the issue's bounds holds."""
    verdicts: dict[str, bool] = {}
    print("\n(a) share of episodes with pvp_error_m <= K (95% Wilson interval); target [0.90, 0.99]")
    print(f"{'set':<12} {'n':>5} {'share':>7}  95% CI         {'Gaussian':>10} {'minor/major':>12}")
    pooled = sum(r.pvp_error_m <= r.k_m for r in rows) / len(rows)
    verdicts["coverage in [0.90, 0.99]"] = 0.90 <= pooled <= 0.99
    print(_share_line("pooled", rows))
    for s in sorted({r.set for r in rows}):
        print(_share_line(s, [r for r in rows if r.set == s]))
    print(_share_line("pooled*", rows, "route_error_m") + "   * error to the route's own PVP pose")
    print("Gaussian: the mean mass of the linearised N(0, Σ) within K, the share K's definition predicts "
          "(0.95 for a round Σ, 0.986 for a line); minor/major: the median ratio of Σ's axes (sd)")

    print("\n(b) error and K per L bin")
    print(f"{'L (m)':<10} {'n':>5} {'mean err':>9} {'median err':>11} {'mean K':>7} {'share<=K':>9}")
    means = []
    for a, b in zip(L_EDGES_M[:-1], L_EDGES_M[1:], strict=True):
        band = [r for r in rows if a <= r.travel_m < b or (b == L_EDGES_M[-1] and r.travel_m == b)]
        if not band:
            print(f"{a:.0f}-{b:.0f}  {0:>5}")
            continue
        err = [r.pvp_error_m for r in band]
        means.append(statistics.fmean(err))
        print(f"{f'{a:.0f}-{b:.0f}':<10} {len(band):>5} {means[-1]:>9.2f} {statistics.median(err):>11.2f} "
              f"{statistics.fmean(r.k_m for r in band):>7.2f} {sum(r.pvp_error_m <= r.k_m for r in band) / len(band):>9.3f}")
    outside = sum(not L_EDGES_M[0] <= r.travel_m <= L_EDGES_M[-1] for r in rows)
    monotone = all(x < y for x, y in zip(means[:-1], means[1:], strict=True))
    verdicts["mean error monotone in L"] = monotone
    print(f"mean error monotone in L: {'yes' if monotone else 'NO'}" + (f"; {outside} episodes with L outside 30-150 m" if outside else ""))

    k = np.array([r.k_m for r in rows])
    print("\n(c) K (m): histogram in 1 m bins, quantiles")
    top = int(math.ceil(k.max())) if len(k) else 1
    counts, _ = np.histogram(k, bins=np.arange(0, top + 1))
    print(" ".join(f"{j}-{j + 1}" .rjust(6) for j in range(top)))
    print(" ".join(f"{c:>6}" for c in counts))
    quantiles = np.quantile(k, K_QUANTILES)
    print("  ".join(f"q{int(q * 100):02d} {v:.2f}" for q, v in zip(K_QUANTILES, quantiles, strict=True))
          + f"  min {k.min():.2f}  max {k.max():.2f}  mean {k.mean():.2f}")
    print(f"share of K in [0.5, 6] m: {np.mean((k >= 0.5) & (k <= 6.0)):.3f}")
    for s in sorted({r.set for r in rows}):
        ks = np.array([r.k_m for r in rows if r.set == s])
        print(f"  {s}: mean {ks.mean():.2f}, median {np.median(ks):.2f}, max {ks.max():.2f}, "
              f"share in [0.5, 6] m {np.mean((ks >= 0.5) & (ks <= 6.0)):.3f}")

    floors = [r for r in rows if r.set == "buildings"]
    print(f"\n(d) time to make a mapped prior on building floors ({len(floors)} episodes); target <= {TIME_TARGET_S} s")
    if floors:
        print(f"{'part':<16} {'wall median s':>14} {'wall max s':>11} {'CPU median s':>13} {'CPU max s':>10}")
        for name, wall, cpu in (("traversal draw", [r.draw_s for r in floors], [r.draw_cpu_s for r in floors]),
                                ("prior grid", [r.grid_s for r in floors], [r.grid_cpu_s for r in floors]),
                                ("total", [r.draw_s + r.grid_s for r in floors], [r.draw_cpu_s + r.grid_cpu_s for r in floors])):
            print(f"{name:<16} {statistics.median(wall):>14.3f} {max(wall):>11.3f} {statistics.median(cpu):>13.3f} {max(cpu):>10.3f}")
        verdicts[f"CPU time per building episode <= {TIME_TARGET_S} s"] = max(r.draw_cpu_s + r.grid_cpu_s for r in floors) <= TIME_TARGET_S
    every = [r.draw_s + r.grid_s for r in rows]
    print(f"all episodes, wall: median {statistics.median(every):.3f} s, max {max(every):.3f} s")
    return verdicts


def _write(rows: list[Measured], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "mapped_prior.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(asdict(rows[0])))
        writer.writeheader()
        writer.writerows(asdict(r) for r in rows)
    print(f"\nwrote {out / 'mapped_prior.csv'}")
    try:
        import matplotlib
    except ImportError:
        print("matplotlib missing (pip install -e '.[viz]'): no figure")
        return
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    k = [r.k_m for r in rows]
    left.hist(k, bins=np.arange(0, math.ceil(max(k)) + 1))
    left.set_xlabel("K (m)")
    left.set_ylabel("episodes")
    left.set_title("K of the mapped prior")
    inside = [r for r in rows if r.pvp_error_m <= r.k_m]
    beyond = [r for r in rows if r.pvp_error_m > r.k_m]
    right.scatter([r.travel_m for r in inside], [r.pvp_error_m for r in inside], s=4, label="error <= K")
    right.scatter([r.travel_m for r in beyond], [r.pvp_error_m for r in beyond], s=8, c="red", label="error > K")
    right.set_xlabel("L (m)")
    right.set_ylabel("|predicted - true PVP| (m)")
    right.legend()
    fig.tight_layout()
    fig.savefig(out / "mapped_prior.png", dpi=120)
    print(f"wrote {out / 'mapped_prior.png'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workspaces", nargs="+", default=None,
                    help="map YAML files or folders, or procedural:<seed> (default: the shared buildings and apartments, "
                         "else 16 procedural homes)")
    ap.add_argument("--episodes", type=int, default=1000, help="episodes (default 1000)")
    ap.add_argument("--seed", type=int, default=22, help="benchmark seed (default 22)")
    ap.add_argument("--targets", type=int, default=1, help="candidate PVPs per episode (default 1; candidate 0 is measured)")
    ap.add_argument("--out", type=Path, default=None, help="folder for mapped_prior.csv and mapped_prior.png")
    args = ap.parse_args()
    names = _names(args.workspaces or _default_workspaces())
    run = RunConfig(names, args.seed, EpisodeConfig(prior_model="mapped", n_targets=args.targets))
    rows: list[Measured] = []
    t0 = time.perf_counter()
    for i in range(args.episodes):
        m = measure(run, i)
        if m is not None:
            rows.append(m)
        if (i + 1) % 100 == 0:
            print(f"{i + 1} episodes, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    print(f"{len(rows)} mapped episodes (seed {args.seed}) on {len(names)} workspaces in {time.perf_counter() - t0:.0f} s")
    verdicts = report(rows)
    if args.out is not None:
        _write(rows, args.out)
    print("\nissue 22: " + "; ".join(f"{name}: {'yes' if held else 'NO'}" for name, held in verdicts.items()))


if __name__ == "__main__":
    main()
