"""Actor and critic networks of the RLP subgoal regressors f_ON and f_ALC (SPEC §9, paper §RLP).

The paper's actor is "two convolutional layers followed by a fully connected layer" regressing a 2-D
subgoal; the critic has "a similar structure" whose last layer regresses one state value. Here:

``SoftArgmaxActor`` (architecture ``"softargmax"``, version 1) **[ours, within the paper's shape]**::

    x (N, 1, 240, 240) in [0, 1]
    conv1: 1 -> c1, kernel 8, stride 4, padding 2, ReLU      -> (N, c1, 60, 60)
    conv2: c1 -> c2, kernel 3, stride 1, padding 1           -> (N, c2, 60, 60)  one heat map per channel
    spatial soft-argmax per channel (parameter free)         -> (N, c2, 2) expected (u, v)
    fc: 2·c2 -> 2                                            -> (N, 2) subgoal (u, v) in crop coordinates

- A CNN that flattens a feature map into an FC layer has to *learn* positions from weights, which is
  slow and imprecise for a 1 % target (0.3 m on a ~25 m crop). The soft-argmax makes every heat map an
  expected coordinate, so the network only has to learn *what* to light up (the top disk); the FC
  layer mixes the channels' coordinates (initialised to their mean). The soft-argmax is parameter
  free, so the learned layers are still exactly two conv layers and one FC layer.
- Kernel 8 / stride 4 / padding 2 centres feature pixel ``j`` exactly on crop coordinate
  ``(j + 0.5) / 60``: no half-pixel bias, and the map is equivariant to the flips the training uses.
- The output is not squashed: a point outside [0, 1]² is a subgoal outside the crop, which the
  planner treats as invalid (paper §Integrating).

``PooledCritic`` (architecture ``"pooled"``, version 1): the same two conv layers (own weights),
average-pooled to 4×4, then ``fc: 16·c2 -> 1`` for the scalar V.

One forward of the default actor on a 1×1×240×240 input takes about 0.3 ms on one CPU core.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from alcon._extras import require

if TYPE_CHECKING:  # the checker sees torch's own types; at run time a missing torch gives the install hint
    import torch
    from torch import nn
else:
    torch = require("torch", "learn")
    nn = torch.nn

ARCH_ACTOR = "softargmax"
ARCH_CRITIC = "pooled"
ARCH_VERSION = 1
DEFAULT_CHANNELS: tuple[int, int] = (8, 8)
"""(c1, c2) of both networks."""
DEFAULT_K1: int = 8
"""conv1 kernel of both networks."""


class Trunk(nn.Module):
    """conv1 -> ReLU -> conv2: the shared architecture (not shared weights) of actor and critic.

    conv1 has stride 4 and an even kernel ``k1`` (4 or 8) padded by ``(k1 - 4) / 2``, which centres
    output pixel ``j`` on input coordinate ``4j + 1.5``, i.e. crop coordinate ``(j + 0.5) / 60``.
    """

    def __init__(self, c1: int, c2: int, k1: int = 8) -> None:
        super().__init__()
        if k1 not in (4, 8):
            raise ValueError(f"conv1 kernel must be 4 or 8, not {k1}")
        self.conv1 = nn.Conv2d(1, c1, kernel_size=k1, stride=4, padding=(k1 - 4) // 2)
        self.conv2 = nn.Conv2d(c1, c2, kernel_size=3, stride=1, padding=1)

    def forward(self, x: Any) -> Any:
        return self.conv2(torch.relu(self.conv1(x)))


def soft_argmax(heat: Any) -> Any:
    """Expected ``(u, v)`` of ``softmax(heat)`` over each channel: ``(N, C, H, W) -> (N, C, 2)``.

    Pixel ``[i, j]``'s centre is ``((j + 0.5) / W, (i + 0.5) / H)`` (crop coordinates).
    """
    n, c, h, w = heat.shape
    p = torch.softmax(heat.reshape(n, c, h * w), dim=-1).reshape(n, c, h, w)
    us = (torch.arange(w, dtype=heat.dtype, device=heat.device) + 0.5) / w
    vs = (torch.arange(h, dtype=heat.dtype, device=heat.device) + 0.5) / h
    u = (p.sum(dim=2) * us).sum(dim=-1)
    v = (p.sum(dim=3) * vs).sum(dim=-1)
    return torch.stack([u, v], dim=-1)


class SoftArgmaxActor(nn.Module):
    """The actor: crop image -> subgoal ``(u, v)`` in crop coordinates."""

    def __init__(self, c1: int = DEFAULT_CHANNELS[0], c2: int = DEFAULT_CHANNELS[1], k1: int = DEFAULT_K1) -> None:
        super().__init__()
        self.c1, self.c2, self.k1 = c1, c2, k1
        self.trunk = Trunk(c1, c2, k1)
        self.fc = nn.Linear(2 * c2, 2)
        with torch.no_grad():  # start as the mean of the channels' expected coordinates
            self.fc.weight.zero_()
            self.fc.weight[0, 0::2] = 1.0 / c2
            self.fc.weight[1, 1::2] = 1.0 / c2
            self.fc.bias.zero_()

    def forward(self, x: Any) -> Any:
        coords = soft_argmax(self.trunk(x))  # (N, c2, 2) as u0, v0, u1, v1, ... once flattened
        return self.fc(coords.flatten(1))

    def architecture(self) -> dict[str, Any]:
        return {"name": ARCH_ACTOR, "version": ARCH_VERSION, "c1": self.c1, "c2": self.c2, "k1": self.k1}


class PooledCritic(nn.Module):
    """The critic: crop image -> scalar state value V."""

    def __init__(self, c1: int = DEFAULT_CHANNELS[0], c2: int = DEFAULT_CHANNELS[1], k1: int = DEFAULT_K1) -> None:
        super().__init__()
        self.c1, self.c2, self.k1 = c1, c2, k1
        self.trunk = Trunk(c1, c2, k1)
        self.pool = nn.AdaptiveAvgPool2d(4)
        self.fc = nn.Linear(16 * c2, 1)

    def forward(self, x: Any) -> Any:
        return self.fc(self.pool(torch.relu(self.trunk(x))).flatten(1)).squeeze(-1)

    def architecture(self) -> dict[str, Any]:
        return {"name": ARCH_CRITIC, "version": ARCH_VERSION, "c1": self.c1, "c2": self.c2, "k1": self.k1}


def build(arch: dict[str, Any]) -> Any:
    """The (untrained) module an architecture record names; raises ``ValueError`` if unknown."""
    name, version = arch.get("name"), arch.get("version")
    if version != ARCH_VERSION:
        raise ValueError(f"unsupported architecture version {version!r} (this alcon knows {ARCH_VERSION})")
    c1, c2 = int(arch.get("c1", DEFAULT_CHANNELS[0])), int(arch.get("c2", DEFAULT_CHANNELS[1]))
    k1 = int(arch.get("k1", DEFAULT_K1))
    if name == ARCH_ACTOR:
        return SoftArgmaxActor(c1, c2, k1)
    if name == ARCH_CRITIC:
        return PooledCritic(c1, c2, k1)
    raise ValueError(f"unknown architecture {name!r}")
