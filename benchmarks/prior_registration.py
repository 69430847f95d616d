"""Prior registration measured where the truth is known (issue 25; :mod:`alcon.planning.prior_registration`).

Plays episodes of a planner (``alcon+`` by default, or ``nf``) under the mapped prior (SPEC §4.1)
on the LD-ALC suite's workspaces and protocol (SPEC §15), at each change rate asked (§4.2), and at
every decision registers candidate 0's prior window against the internal map. It reports

* per K bin (0-2, 2-4, 4-6, > 6 m): the share of decisions with overlap enough to register, the
  error of the registered PVP against the true PVP beside ``pvp_error_m`` (the prediction's,
  no registration), over the decisions that registered and over those that also fit;
* the rotation found against the prior's true local rotation (the odometry's heading error at
  the PVP pose) and the share of true errors inside the registration's 95% radius;
* how often the fitness flags the prior (a registration that does not fit) against the truth:
  the window changed (a closed door or a moved or removed object within the window radius of
  the true PVP), the prediction failed (SPEC §4.7), or neither;
* the PVP as **tracked** (:mod:`alcon.planning.prior_tracking`: the prior around the robot registered
  at each decision within a small search of the last transform, from the identity at the start,
  as ``alcon+reg`` does on its way): per K bin, at the decisions where the robot stands within
  ``--near-m`` of the true PVP, the error of candidate 0's prediction placed by the transform
  beside ``pvp_error_m``;
* the median milliseconds per registration and per tracking step, and per decision of the planner.

Catastrophic failures (``--failure-rate``; none in the suite) are kept out of the error table
(their prediction is not the mapped estimate). ``used`` columns: what ``alcon+reg`` would use.
Serial, one process:

    python benchmarks/prior_registration.py --episodes 20 --seed 4242 --rates 0,0.3 --out /tmp/registration
    python benchmarks/prior_registration.py --episodes 12 --seed 4242 --rates 0.3 --failure-rate 0.3

``--out`` writes ``registration.csv`` (one line per decision).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import statistics
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from alcon.eval.runner import RunConfig, episode_spec, run_episode
from alcon.eval.suites import data_dir, suite, suite_workspaces
from alcon.eval.summary import workspace_set
from alcon.planners.episode import Step
from alcon.planners.registered import RegisteredConfig
from alcon.planning.prior_registration import RegistrationConfig, RigidTransform, register_prior
from alcon.planning.prior_tracking import track_prior
from alcon.sim.episodes import EpisodeSpec
from alcon.sim.odometry import wrap_rad
from alcon.world.change import ChangeConfig
from alcon.world.grid import GridFrame

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
K_EDGES_M = (0.0, 2.0, 4.0, 6.0, math.inf)
"""The issue's K bins (m)."""


@dataclass(frozen=True)
class Decided:
    """One decision's registration of candidate 0."""

    rate: float
    episode: int
    set: str
    decision: int
    k_m: float
    pvp_error_m: float
    prior_failed: bool
    window_changed: bool
    registered: bool
    reg_error_m: float
    fitness: float
    overlap: int
    fits: bool
    radius95_m: float
    runner_up: float
    window: int
    shift_m: float
    start_m: float
    dtheta_deg: float
    true_dtheta_deg: float
    ms: float
    robot_to_pvp_m: float
    tracked_error_m: float
    track_ms: float


def true_rotation_rad(spec: EpisodeSpec) -> float:
    """The rotation that takes the prior's window back onto the truth near candidate 0's PVP: the
    true heading minus the estimated one at the PVP pose (the window was mapped from poses near it)."""
    tv = spec.traversal
    if tv is None:
        return 0.0
    i = tv.pvp_indices[0]
    return float(wrap_rad(tv.true_poses[i][2] - tv.estimated_poses[i][2]))


def window_changed(spec: EpisodeSpec, frame: GridFrame, radius_m: float) -> bool:
    """A closed door's cell or a moved or removed object's old box within ``radius_m`` of the true PVP."""
    if spec.change is None:
        return False
    pvp = np.asarray(spec.targets[0].pvp_xy)
    doors = spec.change.closed_cells
    if len(doors) and (np.hypot(*(frame.cell_to_world(doors) - pvp).T) <= radius_m).any():
        return True
    for m in spec.change.objects:
        x0, y0, x1, y1 = m.old_bounds_xy
        dx, dy = max(x0 - pvp[0], 0.0, pvp[0] - x1), max(y0 - pvp[1], 0.0, pvp[1] - y1)
        if math.hypot(dx, dy) <= radius_m:
            return True
    return False


def play(run: RunConfig, episode: int, planner: str, rate: float, config: RegistrationConfig) -> tuple[list[Decided], list[float]]:
    spec = episode_spec(run, episode)
    if spec is None:
        return [], []
    t0 = spec.targets[0]
    rows: list[Decided] = []
    true_dtheta = math.degrees(true_rotation_rad(spec))
    start_m = math.hypot(t0.pred_xy[0] - spec.start_xy[0], t0.pred_xy[1] - spec.start_xy[1])
    changed: list[bool] = []
    tracked = [RigidTransform()]

    def trace(step: Step) -> None:
        if step.final:
            return
        obs = step.decision.obs
        if not changed:
            changed.append(window_changed(spec, obs.internal.frame, config.window_radius_m))
        robot_xy = obs.internal.cell_to_world(obs.cell)
        t = time.perf_counter()
        tracked[0], _ = track_prior(tracked[0], obs.internal.cells, obs.prior.grid.cells, obs.internal.frame, robot_xy)
        track = ((time.perf_counter() - t) * 1e3, math.dist(robot_xy, t0.pvp_xy), math.dist(tracked[0].apply(t0.pred_xy), t0.pvp_xy))
        t = time.perf_counter()
        reg = register_prior(obs.internal.cells, obs.prior.grid.cells, obs.internal.frame, obs.prior.predictions_xy[0], obs.prior.k_m[0],
                             config)
        ms = (time.perf_counter() - t) * 1e3
        if reg is None:
            rows.append(Decided(rate, episode, workspace_set(spec.workspace), obs.decision, t0.k_m, spec.pvp_error_m, t0.prior_failed,
                                changed[0], False, math.nan, math.nan, 0, False, math.nan, math.nan, 0, math.nan, start_m, math.nan,
                                true_dtheta, ms, track[1], track[2], track[0]))
            return
        x, y = reg.registered_xy()
        rows.append(Decided(rate, episode, workspace_set(spec.workspace), obs.decision, t0.k_m, spec.pvp_error_m, t0.prior_failed,
                            changed[0], True, math.hypot(x - t0.pvp_xy[0], y - t0.pvp_xy[1]), reg.fitness, reg.overlap, reg.fits,
                            reg.radius95_m, reg.runner_up, len(reg.window_cells), math.hypot(reg.dx_m, reg.dy_m), start_m,
                            math.degrees(reg.dtheta_rad), true_dtheta, ms, track[1], track[2], track[0]))

    row = run_episode(run, spec, planner, trace=trace)
    return rows, [row.decision_ms_median]


def _median(values: list[float]) -> float:
    return statistics.median(values) if values else math.nan


GATE = RegisteredConfig()
"""alcon+reg's defaults, whose gate the ``used`` columns apply."""


def gated(r: Decided, config: RegisteredConfig = GATE) -> bool:
    """Whether alcon+reg would use this registration (its gate but for the spent disks)."""
    return (r.fits and r.overlap >= max(config.min_overlap, config.min_seen_share * r.window) and r.runner_up <= config.max_runner_up
            and r.radius95_m + config.radius_margin_m < r.k_m)


def report(rows: list[Decided], decision_ms: list[float], near_m: float) -> None:
    for rate in sorted({r.rate for r in rows}):
        at = [r for r in rows if r.rate == rate]
        print(f"\nchange rate {rate}: {len({r.episode for r in at})} episodes, {len(at)} decisions")
        print("(a) registered PVP error against the prediction's (pvp_error_m), catastrophic failures left out")
        print(f"{'K (m)':<7} {'dec':>5} {'reg':>6} {'pred err':>9} {'reg err':>8} {'better':>7} | {'fit':>5} {'pred err':>9} "
              f"{'reg err':>8} {'better':>7} {'in r95':>7} | {'used':>5} {'pred err':>9} {'reg err':>8} {'better':>7} {'worse':>6}")
        for a, b in zip(K_EDGES_M[:-1], K_EDGES_M[1:], strict=True):
            band = [r for r in at if a <= r.k_m < b and not r.prior_failed]
            reg = [r for r in band if r.registered]
            fit = [r for r in reg if r.fits]
            label = f"{a:.0f}-{b:.0f}" if math.isfinite(b) else f">{a:.0f}"
            if not band:
                print(f"{label:<7} {0:>5}")
                continue

            def cols(sub: list[Decided]) -> str:
                if not sub:
                    return f"{'-':>9} {'-':>8} {'-':>7}"
                better = sum(r.reg_error_m < r.pvp_error_m for r in sub) / len(sub)
                return f"{_median([r.pvp_error_m for r in sub]):>9.2f} {_median([r.reg_error_m for r in sub]):>8.2f} {better:>7.2f}"

            inside = sum(r.reg_error_m <= r.radius95_m for r in fit) / len(fit) if fit else math.nan
            used = [r for r in fit if gated(r)]
            worse = sum(r.reg_error_m > r.pvp_error_m + 0.5 for r in used) / len(used) if used else math.nan
            print(f"{label:<7} {len(band):>5} {len(reg) / len(band):>6.2f} {cols(reg)} | {len(fit):>5} {cols(fit)} {inside:>7.2f} | "
                  f"{len(used):>5} {cols(used)} {worse:>6.2f}")
        print("dec: decisions; reg: share registered (overlap enough); errors are medians over decisions (m); better: share "
              "of decisions whose registered PVP is nearer the truth; fit: decisions whose registration fits; in r95: share of "
              "true errors within the registration's 95% radius; used: fitting decisions alcon+reg's gate passes "
              "(RegisteredConfig: overlap, seen share, runner-up, narrowing); worse: share of them worse than the prediction by 0.5 m")
        reg = [r for r in at if r.registered and not r.prior_failed]
        if reg:
            rot = [abs(r.dtheta_deg - r.true_dtheta_deg) for r in reg if r.fits]
            print(f"rotation: true |dtheta| median {_median([abs(r.true_dtheta_deg) for r in reg]):.1f} deg, "
                  f"|found - true| median {_median(rot):.1f} deg over fitting registrations")
        print(f"(b) the tracked PVP against the prediction where the robot is within {near_m:g} m of the true PVP")
        print(f"{'K (m)':<7} {'dec':>5} {'eps':>4} {'pred err':>9} {'tracked':>8} {'better':>7}")
        for a, b in zip(K_EDGES_M[:-1], K_EDGES_M[1:], strict=True):
            near = [r for r in at if a <= r.k_m < b and not r.prior_failed and r.robot_to_pvp_m <= near_m]
            label = f"{a:.0f}-{b:.0f}" if math.isfinite(b) else f">{a:.0f}"
            better = sum(r.tracked_error_m < r.pvp_error_m for r in near) / len(near) if near else math.nan
            print(f"{label:<7} {len(near):>5} {len({r.episode for r in near}):>4} {_median([r.pvp_error_m for r in near]):>9.2f} "
                  f"{_median([r.tracked_error_m for r in near]):>8.2f} {better:>7.2f}")
        print("(c) fitness flags (registered but not fitting) against the truth, per decision and per episode (flagged at any decision)")
        print(f"{'truth':<22} {'decisions':>9} {'flagged':>8} {'episodes':>9} {'flagged':>8}")
        groups = (("window changed", lambda r: r.window_changed and not r.prior_failed),
                  ("prediction failed", lambda r: r.prior_failed),
                  ("neither", lambda r: not r.window_changed and not r.prior_failed))
        for name, pick in groups:
            sub = [r for r in at if pick(r) and r.registered]
            eps = sorted({r.episode for r in at if pick(r)})
            flagged_eps = {r.episode for r in sub if not r.fits}
            share = sum(not r.fits for r in sub) / len(sub) if sub else math.nan
            print(f"{name:<22} {len(sub):>9} {share:>8.2f} {len(eps):>9} {len(flagged_eps) / len(eps) if eps else math.nan:>8.2f}")
    ms = [r.ms for r in rows]
    track_ms = [r.track_ms for r in rows]
    print(f"\nregistration: median {_median(ms):.1f} ms, 90% {np.percentile(ms, 90):.1f} ms, max {max(ms):.1f} ms over {len(ms)} calls; "
          f"tracking: median {_median(track_ms):.1f} ms, 90% {np.percentile(track_ms, 90):.1f} ms; "
          f"the planner's median decision (median of episode medians) {_median(decision_ms):.1f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--seed", type=int, default=4242)
    ap.add_argument("--rates", default="0,0.3", help="change rates, comma-separated")
    ap.add_argument("--planner", default="alcon+", help="the planner played (alcon+ or nf)")
    ap.add_argument("--failure-rate", type=float, default=0.0, help="catastrophic prior failures (SPEC §4.7; 0 in the suite)")
    ap.add_argument("--data-dir", default=str(DATA))
    ap.add_argument("--near-m", type=float, default=6.0, help="table (b): decisions with the robot this close to the true PVP")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    ld = suite("ld-alc")
    workspaces = suite_workspaces(ld, data_dir(args.data_dir))
    config = RegistrationConfig()
    rows: list[Decided] = []
    decision_ms: list[float] = []
    for rate in (float(r) for r in args.rates.split(",")):
        protocol = replace(ld.episode, change=ChangeConfig(rate=rate), prior_failure_rate=args.failure_rate)
        run = RunConfig(workspaces, seed=args.seed, episode=protocol)
        for i in range(args.episodes):
            got, ms = play(run, i, args.planner, rate, config)
            rows += got
            decision_ms += ms
    report(rows, decision_ms, args.near_m)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        with (args.out / "registration.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(asdict(rows[0])))
            w.writeheader()
            w.writerows(asdict(r) for r in rows)


if __name__ == "__main__":
    main()
