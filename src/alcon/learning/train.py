"""Train f_ON or f_ALC: one actor-critic loop, CleanRL style, read top to bottom (SPEC §9–§10).

``alcon train on`` runs :func:`run_train`, which runs :func:`train`.

**The RL problem [paper §RLP, formulation ours].** Each synthetic score map is a one-step episode:
the state s is the cropped score map, the action a = actor(s) a subgoal (u, v), and the episode ends
on arrival (s′ is terminal). With e the Euclidean distance from a to the ground truth in metres:

- reward [paper: "the inverse of the loss"]: r = 1 / (1 + e); 1 on the target, 0.5 at 1 m;
- oracle value: V_oracle(s) = r* = the reward of the oracle action (the ground truth itself) = 1;
- advantage [paper: A = R + γ·Q(s, a) − V(s)]: with s′ terminal the bootstrap term is 0 (γ = 0.9 is
  kept in the config but cannot act), so A = r − V(s);
- loss [paper]: L = A² + k·|V_pred − V_oracle|, k = 0.1, lr = 1e-3 for both networks.

How each network learns from L: r is a differentiable function of the actor's output (through e), so
∂A²/∂θ_actor = 2·A·∂r/∂θ: with A ≤ 0 minimising A² raises the reward, i.e. pulls a onto the ground
truth. The critic's V in A is detached and floored at r: V_oracle is an upper bound of every return,
so a critic estimate below the obtained return is a critic error, and without the floor it would push
the actor *away* from the target. The critic learns only from k·|V_pred − V_oracle|; its output bias
starts at r* = 1. (Since every episode is one step with a known optimum, V_oracle is the constant 1
and the critic learns nothing a constant would not: that is what the paper's loss amounts to here.
The actor term A² = (e / (1 + e))² near the optimum is ≈ e², a squared metric error.)

The paper's generic reward (0.001 × the sum of scores, scaled to [0, 1], in a 2 m disk around the
reached point) is not what f_ON/f_ALC optimise (the paper specifies their reward as the inverse
loss); it is reported as ``charts/val_generic_reward`` and :func:`generic_reward` computes it on a
grid.

**Beyond the paper [ours].** Adam with a cosine decay of the learning rate from lr to
``lr_final_frac``·lr (precision at the end), batches of 32, and the eight flips/rotations of the
square crop applied on the fly per batch (exact in crop space: targets move with the image).
Validation uses 500 fresh maps on workspaces the training never saw.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alcon._extras import require
from alcon.errors import AlconError
from alcon.learning.synthetic import Augment


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on."""

    kind: Literal["on", "alc"] = "on"
    """Which model: ``"on"`` (three disks, target = the 255 disk) or ``"alc"`` (one disk at the RPG)."""
    n_maps: int = 3000
    """Synthetic training score maps [paper: 3,000]."""
    n_val: int = 500
    """Validation score maps, on workspaces the training does not use."""
    epochs: int = 10
    """Passes over the training maps."""
    batch_size: int = 32
    """Maps per gradient step."""
    lr: float = 1e-3
    """Adam learning rate of actor and critic [paper]."""
    lr_final_frac: float = 0.05
    """The learning rate decays (cosine) to this fraction of ``lr`` by the last step."""
    gamma: float = 0.9
    """Discount [paper]; episodes are one step, so it multiplies a terminal value of 0."""
    critic_coef: float = 0.1
    """k in L = A² + k·|V_pred − V_oracle| [paper]."""
    seed: int = 0
    """Seeds the maps (numpy Generator), the initial weights and the batch order (torch)."""
    n_workspaces: int = 40
    """Procedural homes the training maps are drawn on."""
    n_val_workspaces: int = 10
    """Further procedural homes (other seeds) the validation maps are drawn on."""
    shared_dirs: tuple[str, ...] = ()
    """Folders of real map YAMLs added to the training workspaces."""
    k_range_m: tuple[float, float] = (0.5, 6.0)
    """K range of the ALC maps (SPEC §10, the episode K range)."""
    channels: tuple[int, int] = (8, 8)
    """(c1, c2): channels of conv1 and conv2 of both networks."""
    kernel1: int = 8
    """conv1 kernel of both networks (4 or 8; stride 4)."""
    augment: Augment = Augment()
    """Augmentation of the synthetic maps (training and validation alike)."""
    online_dihedral: bool = True
    """Apply a random flip/rotation of the crop to each batch."""
    threads: int | None = 1
    """torch CPU threads during training (restored afterwards); None keeps torch's setting. One is
    the robust default: on a busy 2-core machine two threads ran 4–5× *slower* per step than one."""
    out: str | None = None
    """Write the weights here (``.safetensors`` plus a ``.json`` sidecar); None writes nothing."""
    tensorboard_dir: str | None = None
    """Write TensorBoard scalars here; None writes none."""
    progress: bool = True
    """Show a tqdm progress bar."""


@dataclass
class TrainResult:
    """What :func:`train` returns."""

    actor: Any
    """Trained actor (torch module, eval mode)."""
    critic: Any
    """Trained critic (torch module, eval mode)."""
    config: TrainConfig
    validation: dict[str, float]
    """Final validation errors in metres: median_m, mean_m, p90_m, rms_m, rms_x_m, rms_y_m; n."""
    data_time_s: float
    """Seconds spent generating the maps."""
    train_time_s: float
    """Seconds from the start of :func:`train` to the end of the last validation (data included)."""
    history: list[dict[str, float]] = field(default_factory=list)
    """Per epoch: epoch, actor/critic loss, val_median_m, val_rms_m, lr."""
    out: Path | None = None
    """Where the weights were written, if anywhere."""
    workspaces: str = ""
    """Where the training free masks came from (procedural source, real map folders)."""
    validation_clean: dict[str, float] = field(default_factory=dict)
    """The same errors on un-augmented maps of the validation workspaces."""


def generic_reward(score_map: ArrayLike, cell_rc: ArrayLike, resolution_m: float = 0.1, radius_m: float = 2.0) -> float:
    """The paper's generic reward: 0.001 × the sum of scores (scaled to [0, 1]) within ``radius_m``
    of the reached cell ``(row, col)``."""
    scores = np.asarray(score_map, dtype=np.float64)
    r, c = (float(v) for v in np.asarray(cell_rc, dtype=float))
    rad = radius_m / resolution_m
    r0, r1 = max(int(np.ceil(r - rad)), 0), min(int(np.floor(r + rad)) + 1, scores.shape[0])
    c0, c1 = max(int(np.ceil(c - rad)), 0), min(int(np.floor(c + rad)) + 1, scores.shape[1])
    if r1 <= r0 or c1 <= c0:
        return 0.0
    dr = (np.arange(r0, r1) - r)[:, None]
    dc = (np.arange(c0, c1) - c)[None, :]
    inside = dr * dr + dc * dc <= rad * rad
    return 0.001 * float(scores[r0:r1, c0:c1][inside].sum()) / 255.0


def _dihedral(x: Any, y: Any, k: int) -> tuple[Any, Any]:
    """The k-th (0..7) flip/transpose of square images ``x`` (N,1,S,S) and their targets (u, v)."""
    u, v = y[:, 0], y[:, 1]
    if k & 1:  # flip along u (columns)
        x, u = x.flip(-1), 1.0 - u
    if k & 2:  # flip along v (rows)
        x, v = x.flip(-2), 1.0 - v
    if k & 4:  # transpose: swap u and v
        x, u, v = x.transpose(-1, -2), v, u
    torch = require("torch", "learn")
    return x, torch.stack([u, v], dim=1)


def _errors(pred: NDArray[np.float64], y: NDArray[np.float64], side_m: NDArray[np.float64]) -> dict[str, float]:
    d = (pred - y) * side_m[:, None]
    e = np.hypot(d[:, 0], d[:, 1])
    return {
        "median_m": float(np.median(e)),
        "mean_m": float(np.mean(e)),
        "p90_m": float(np.percentile(e, 90)),
        "rms_m": float(np.sqrt(np.mean(e * e))),
        "rms_x_m": float(np.sqrt(np.mean(d[:, 0] ** 2))),
        "rms_y_m": float(np.sqrt(np.mean(d[:, 1] ** 2))),
        "n": int(e.size),
    }


def train(config: TrainConfig = TrainConfig()) -> TrainResult:
    """Generate the maps, train actor and critic, validate, and write the weights if ``config.out``."""
    torch = require("torch", "learn")
    if config.kind not in ("on", "alc"):
        raise AlconError(f"unknown model kind '{config.kind}' (want on or alc)")
    if config.n_maps < 1 or config.n_val < 1 or config.epochs < 1 or config.batch_size < 1:
        raise AlconError("maps, validation maps, epochs and batch size must be at least 1")
    threads_before = torch.get_num_threads()
    if config.threads is not None:
        torch.set_num_threads(config.threads)
    try:
        return _train(config, torch)
    finally:
        torch.set_num_threads(threads_before)


def _train(config: TrainConfig, torch: Any) -> TrainResult:
    from tqdm.auto import tqdm

    from alcon.learning import models, synthetic

    t_start = time.perf_counter()

    # ---- seeding: one numpy Generator for the data, torch for weights and batch order
    rng = np.random.default_rng([config.seed, 0 if config.kind == "on" else 1])
    torch.manual_seed(config.seed)
    order_gen = torch.Generator().manual_seed(config.seed)

    # ---- data: training and validation maps on disjoint workspaces, through the inference crop
    masks = synthetic.default_free_masks(config.seed, config.n_workspaces, config.shared_dirs or None)
    val_masks = synthetic.default_free_masks(config.seed, config.n_val_workspaces, first=config.n_workspaces)
    aug, k_range = config.augment, config.k_range_m
    X, y, tr = synthetic.make_dataset(masks, config.n_maps, config.kind, rng, aug=aug, k_range_m=k_range)
    Xv, yv, trv = synthetic.make_dataset(val_masks, config.n_val, config.kind, rng, aug=aug, k_range_m=k_range)
    side = torch.from_numpy(np.array([t.side_m for t in tr], np.float32))
    side_v = np.array([t.side_m for t in trv], np.float64)
    X_t, y_t = torch.from_numpy(X), torch.from_numpy(y)
    data_time = time.perf_counter() - t_start

    # ---- networks and optimisers
    actor = models.SoftArgmaxActor(*config.channels, config.kernel1)
    critic = models.PooledCritic(*config.channels, config.kernel1)
    v_oracle = 1.0  # r* = 1 / (1 + 0): the oracle action reaches the ground truth
    with torch.no_grad():
        critic.fc.bias.fill_(v_oracle)
    optimizer = torch.optim.Adam(list(actor.parameters()) + list(critic.parameters()), lr=config.lr)
    steps_per_epoch = math.ceil(config.n_maps / config.batch_size)
    total_steps = steps_per_epoch * config.epochs

    def lr_at(step: int) -> float:
        frac = config.lr_final_frac
        return config.lr * (frac + (1.0 - frac) * 0.5 * (1.0 + math.cos(math.pi * step / total_steps)))

    writer = None
    if config.tensorboard_dir is not None:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(config.tensorboard_dir)
        writer.add_text("config", repr(asdict(config)))

    def predict(images: NDArray[np.float32]) -> NDArray[np.float64]:
        actor.eval()
        with torch.inference_mode():
            pred = [actor(torch.from_numpy(images[i : i + 250])).double().numpy() for i in range(0, len(images), 250)]
        actor.train()
        return np.concatenate(pred)

    def validate() -> tuple[dict[str, float], float]:
        pred = predict(Xv)
        return _errors(pred, yv.astype(np.float64), side_v), _mean_generic_reward(Xv, pred, side_v)

    # ---- the loop
    history: list[dict[str, float]] = []
    step = 0
    val: dict[str, float] = {}
    bar = tqdm(total=total_steps, desc=f"train {config.kind}", disable=not config.progress, unit="step")
    for epoch in range(config.epochs):
        perm = torch.randperm(config.n_maps, generator=order_gen)
        sums = {"actor": 0.0, "critic": 0.0, "reward": 0.0}
        for b in range(steps_per_epoch):
            idx = perm[b * config.batch_size : (b + 1) * config.batch_size]
            xb, yb, sb = X_t[idx], y_t[idx], side[idx]
            if config.online_dihedral:
                xb, yb = _dihedral(xb, yb, int(torch.randint(8, (1,), generator=order_gen)))
            for group in optimizer.param_groups:
                group["lr"] = lr_at(step)

            # one-step episode: act, get the reward, evaluate the state
            action = actor(xb)  # (B, 2) crop coordinates
            err_m = torch.sqrt(((action - yb) ** 2).sum(dim=1) + 1e-12) * sb
            reward = 1.0 / (1.0 + err_m)
            value = critic(xb)
            # A = r + γ·V(s′) − V(s) with s′ terminal (V(s′) = 0); V(s) detached, floored at r (see above)
            next_value = 0.0
            baseline = torch.maximum(value.detach(), reward.detach())
            advantage = reward + config.gamma * next_value - baseline
            actor_loss = (advantage**2).mean()
            critic_loss = config.critic_coef * (value - v_oracle).abs().mean()
            loss = actor_loss + critic_loss

            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()

            a_loss, c_loss, mean_r = actor_loss.item(), critic_loss.item(), reward.mean().item()
            sums["actor"] += a_loss
            sums["critic"] += c_loss
            sums["reward"] += mean_r
            if writer is not None and step % 10 == 0:
                writer.add_scalar("losses/actor", a_loss, step)
                writer.add_scalar("losses/critic", c_loss, step)
                writer.add_scalar("charts/reward", mean_r, step)
                writer.add_scalar("charts/lr", lr_at(step), step)
            step += 1
            bar.update(1)

        val, generic = validate()
        row = {
            "epoch": epoch + 1,
            "actor_loss": sums["actor"] / steps_per_epoch,
            "critic_loss": sums["critic"] / steps_per_epoch,
            "reward": sums["reward"] / steps_per_epoch,
            "val_median_m": val["median_m"],
            "val_rms_m": val["rms_m"],
            "lr": lr_at(step),
            "elapsed_s": time.perf_counter() - t_start,
        }
        history.append(row)
        bar.set_postfix(val_median_m=f"{val['median_m']:.3f}", val_rms_m=f"{val['rms_m']:.3f}")
        if writer is not None:
            writer.add_scalar("charts/val_median_m", val["median_m"], step)
            writer.add_scalar("charts/val_rms_m", val["rms_m"], step)
            writer.add_scalar("charts/val_rms_x_m", val["rms_x_m"], step)
            writer.add_scalar("charts/val_rms_y_m", val["rms_y_m"], step)
            writer.add_scalar("charts/val_generic_reward", generic, step)
    bar.close()
    if writer is not None:
        writer.close()

    # ---- the same validation workspaces without any augmentation: clean disks, as planners draw them
    del X, X_t
    Xc, yc, trc = synthetic.make_dataset(val_masks, config.n_val, config.kind, rng, aug=Augment.none(), k_range_m=k_range)
    clean = _errors(predict(Xc), yc.astype(np.float64), np.array([t.side_m for t in trc], np.float64))

    actor.eval()
    critic.eval()
    source = f"procedural homes (alcon.world.generator), {config.n_workspaces} train / {config.n_val_workspaces} val"
    if config.shared_dirs:
        source += "; real maps under " + ", ".join(config.shared_dirs)
    result = TrainResult(
        actor, critic, config, val, data_time, time.perf_counter() - t_start, history, workspaces=source, validation_clean=clean
    )
    if config.out is not None:
        from alcon.learning.weights import save_model

        result.out = save_model(config.out, result)
    return result


def _mean_generic_reward(X: NDArray[np.float32], pred: NDArray[np.float64], side_m: NDArray[np.float64]) -> float:
    """Mean generic reward at the predicted points, computed on the crops (pixel sums rescaled to
    0.1 m cells)."""
    n, size = X.shape[0], X.shape[-1]
    centres = (np.arange(size) + 0.5) / size
    total = 0.0
    for i in range(n):
        rad = 2.0 / side_m[i]  # 2 m in crop units
        du = (centres - pred[i, 0]) ** 2
        dv = (centres - pred[i, 1]) ** 2
        inside = dv[:, None] + du[None, :] <= rad * rad
        cell_per_px = (side_m[i] / size / 0.1) ** 2
        total += 0.001 * float(X[i, 0][inside].sum()) * cell_per_px
    return total / max(n, 1)


# --------------------------------------------------------------------------- command line


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``alcon train``."""
    d = TrainConfig()
    parser.add_argument("kind", choices=["on", "alc"], help="which model: on (f_ON) or alc (f_ALC)")
    parser.add_argument("--maps", type=int, default=d.n_maps, help=f"synthetic training maps (default {d.n_maps})")
    parser.add_argument("--val-maps", type=int, default=d.n_val, help=f"validation maps (default {d.n_val})")
    parser.add_argument("--epochs", type=int, default=d.epochs, help=f"passes over the maps (default {d.epochs})")
    parser.add_argument("--batch-size", type=int, default=d.batch_size, help=f"maps per step (default {d.batch_size})")
    parser.add_argument("--lr", type=float, default=d.lr, help=f"Adam learning rate (default {d.lr})")
    parser.add_argument("--seed", type=int, default=d.seed, help=f"random seed (default {d.seed})")
    parser.add_argument(
        "--workspaces", nargs="*", default=[], metavar="DIR", help="folders of real map YAMLs to add to the procedural homes"
    )
    parser.add_argument("--threads", type=int, default=d.threads, help=f"torch CPU threads (default {d.threads})")
    parser.add_argument("--out", default=None, help="output weights file (default ./alcon-<kind>.safetensors)")
    parser.add_argument("--tensorboard", default=None, metavar="DIR", help="write TensorBoard scalars to DIR")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run_train(args: argparse.Namespace) -> int:
    """``alcon train``: train, write the weights and their sidecar, print the validation error."""
    out = args.out if args.out is not None else f"alcon-{args.kind}.safetensors"
    if not str(out).endswith(".safetensors"):
        raise AlconError("the output file must end in .safetensors", source=out)
    config = replace(
        TrainConfig(),
        kind=args.kind,
        n_maps=args.maps,
        n_val=args.val_maps,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        shared_dirs=tuple(str(p) for p in args.workspaces),
        threads=args.threads,
        out=str(out),
        tensorboard_dir=args.tensorboard,
        progress=not args.quiet,
    )
    result = train(config)
    v = result.validation
    print(
        f"{config.kind}: validation median {v['median_m']:.3f} m, rms {v['rms_m']:.3f} m "
        f"(x {v['rms_x_m']:.3f}, y {v['rms_y_m']:.3f}) on {v['n']} maps; "
        f"{result.train_time_s:.0f} s; wrote {result.out}"
    )
    return 0
