"""ALCON fusion of the two regressors' subgoals (SPEC §11), numpy only.

p = w_ALC·p_ALC + (1 − w_ALC)·p_ON [paper]; an output outside the map is invalid and the other one is
used [paper]; with neither valid there is no fused point (the caller falls back, e.g. to TFP).

w_ALC(K) rules, each non-increasing in K (the prior's uncertainty):

- ``inverse-variance`` **[ours, default]**: w = σ²_ON / (σ²_ON + K²/4 + σ²_ALC). σ_ON and σ_ALC are
  per-axis standard deviations in metres (by default the models' validation RMS per axis, from their
  sidecars); K²/4 is the per-axis variance of a point uniform in a disk of radius K.
- ``linear``: clip(1 − K / K_max, 0, 1), K_max = 6 m (the top of the episode K range).
- ``exp``: exp(−K / K₀), K₀ = 2 m **[ours]**: the prior keeps a third of the weight at the
  typical K of 2 m, 5 % at K = 6 m.

Note on σ_ON: the regressors' validation errors are centimetres (they measure how well f_ON finds
*its* target, the top TFP disk), so with them the inverse-variance weight is already below 0.05 at
K = 0.5 m. How far the top TFP disk lies from the PVP is a semantic error of metres; pass it as
``FusionConfig.sigma_on_m`` to make the rule compare like with like.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

Rule = Literal["inverse-variance", "linear", "exp"]
RULES: tuple[str, ...] = ("inverse-variance", "linear", "exp")


def w_alc_inverse_variance(k_m: ArrayLike, sigma_on_m: float, sigma_alc_m: float) -> NDArray[np.float64] | float:
    """σ²_ON / (σ²_ON + K²/4 + σ²_ALC); 0.5 if everything is 0."""
    k = np.maximum(np.asarray(k_m, dtype=float), 0.0)
    s_on, s_alc = float(sigma_on_m) ** 2, float(sigma_alc_m) ** 2
    den = s_on + k * k / 4.0 + s_alc
    w = np.where(den > 0, s_on / np.where(den > 0, den, 1.0), 0.5)
    return _out(w, k_m)


def w_alc_linear(k_m: ArrayLike, k_max_m: float = 6.0) -> NDArray[np.float64] | float:
    """clip(1 − K / K_max, 0, 1)."""
    if k_max_m <= 0:
        raise ValueError(f"k_max_m must be positive, got {k_max_m}")
    k = np.maximum(np.asarray(k_m, dtype=float), 0.0)
    return _out(np.clip(1.0 - k / k_max_m, 0.0, 1.0), k_m)


def w_alc_exp(k_m: ArrayLike, k0_m: float = 2.0) -> NDArray[np.float64] | float:
    """exp(−K / K₀)."""
    if k0_m <= 0:
        raise ValueError(f"k0_m must be positive, got {k0_m}")
    k = np.maximum(np.asarray(k_m, dtype=float), 0.0)
    return _out(np.exp(-k / k0_m), k_m)


def _out(w: NDArray[np.float64], k_m: ArrayLike) -> NDArray[np.float64] | float:
    return float(w) if np.ndim(k_m) == 0 else w


@dataclass(frozen=True)
class FusionConfig:
    """How ALCON weighs f_ALC against f_ON."""

    rule: Rule = "inverse-variance"
    """Which w_ALC(K) rule."""
    k_max_m: float = 6.0
    """K_max of the ``linear`` rule (m)."""
    k0_m: float = 2.0
    """K₀ of the ``exp`` rule (m)."""
    sigma_on_m: float | None = None
    """σ_ON of the ``inverse-variance`` rule (m); None: f_ON's validation RMS per axis."""
    sigma_alc_m: float | None = None
    """σ_ALC of the ``inverse-variance`` rule (m); None: f_ALC's validation RMS per axis."""

    def __post_init__(self) -> None:
        if self.rule not in RULES:
            raise ValueError(f"unknown fusion rule {self.rule!r} (want one of {', '.join(RULES)})")

    def w_alc(
        self, k_m: ArrayLike, sigma_on_m: float | None = None, sigma_alc_m: float | None = None
    ) -> NDArray[np.float64] | float:
        """w_ALC at K; the σ arguments stand in for the config's None σ (e.g. from the sidecars)."""
        if self.rule == "linear":
            return w_alc_linear(k_m, self.k_max_m)
        if self.rule == "exp":
            return w_alc_exp(k_m, self.k0_m)
        s_on = self.sigma_on_m if self.sigma_on_m is not None else sigma_on_m
        s_alc = self.sigma_alc_m if self.sigma_alc_m is not None else sigma_alc_m
        if s_on is None or s_alc is None:
            raise ValueError("the inverse-variance rule needs sigma_on_m and sigma_alc_m")
        return w_alc_inverse_variance(k_m, s_on, s_alc)


def fuse(
    p_on: ArrayLike | None,
    p_alc: ArrayLike | None,
    w: float,
    valid_on: bool = True,
    valid_alc: bool = True,
) -> NDArray[np.float64] | None:
    """w·p_ALC + (1 − w)·p_ON, or the valid one alone, or None if neither is valid.

    A point given as None counts as invalid. Points are any 2-vectors in one frame.
    """
    ok_on = valid_on and p_on is not None and bool(np.all(np.isfinite(np.asarray(p_on, dtype=float))))
    ok_alc = valid_alc and p_alc is not None and bool(np.all(np.isfinite(np.asarray(p_alc, dtype=float))))
    if ok_on and ok_alc:
        w = float(np.clip(w, 0.0, 1.0))
        return w * np.asarray(p_alc, dtype=float) + (1.0 - w) * np.asarray(p_on, dtype=float)
    if ok_alc:
        return np.asarray(p_alc, dtype=float).copy()
    if ok_on:
        return np.asarray(p_on, dtype=float).copy()
    return None
