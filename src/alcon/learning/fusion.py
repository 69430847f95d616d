"""ALCON fusion of the two regressors' subgoals (SPEC §11), numpy only.

p = w_ALC·p_ALC + (1 − w_ALC)·p_ON [paper]; an output outside the map is invalid and the other one is
used [paper]; with neither valid there is no fused point (the caller falls back, e.g. to TFP).

w_ALC(K) rules, each non-increasing in K (the prior's uncertainty):

- ``inverse-variance`` **[ours, default]**: w = σ²_ON / (σ²_ON + σ²_ALC(K)), where σ_ON and σ_ALC(K)
  are the per-axis errors of each planner's proposed point about the true PVP, measured by
  ``alcon calibrate`` and shipped as ``weights/calibration.json`` (:mod:`alcon.learning.calibration`,
  which also says how σ²_ALC(K) holds the prior's spread K²/4 once). Without a usable calibration,
  :func:`resolve_fusion` falls back to ``linear`` with one warning.
- ``linear``: clip(1 − K / K_max, 0, 1), K_max = 6 m (the top of the episode K range).
- ``exp``: exp(−K / K₀), K₀ = 2 m **[ours]**: the prior keeps a third of the weight at the
  typical K of 2 m, 5 % at K = 6 m.

Not the CNNs' validation RMS: that measures how well each CNN finds its own disk (centimetres),
not how far its subgoal is from the PVP (metres), and gave w_ALC ≈ 0 at every K.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alcon.learning.calibration import Calibration, CalibrationStatus, calibration_or_fallback

Rule = Literal["inverse-variance", "linear", "exp"]
RULES: tuple[Rule, ...] = ("inverse-variance", "linear", "exp")


def inverse_variance_weight(var_on_m2: ArrayLike, var_alc_m2: ArrayLike) -> NDArray[np.float64]:
    """var_ON / (var_ON + var_ALC), elementwise; 0.5 where both are 0."""
    on = np.asarray(var_on_m2, dtype=float)
    den = on + np.asarray(var_alc_m2, dtype=float)
    return np.asarray(np.where(den > 0, on / np.where(den > 0, den, 1.0), 0.5), dtype=float)


def w_alc_inverse_variance(k_m: ArrayLike, sigma_on_m: float, sigma_alc_m: float) -> NDArray[np.float64] | float:
    """σ²_ON / (σ²_ON + K²/4 + σ²_ALC) with constant σ (m): σ_ALC is f_ALC's own error beyond the
    prior's spread K²/4; 0.5 if everything is 0."""
    k = np.maximum(np.asarray(k_m, dtype=float), 0.0)
    return _out(inverse_variance_weight(float(sigma_on_m) ** 2, k * k / 4.0 + float(sigma_alc_m) ** 2), k_m)


def w_alc_calibrated(k_m: ArrayLike, calibration: Calibration, sigma_on_m: float | None = None) -> NDArray[np.float64] | float:
    """σ²_ON / (σ²_ON + σ²_ALC(K)) from a calibration (σ_ON overridden by ``sigma_on_m`` if given)."""
    s_on = calibration.sigma_on_m if sigma_on_m is None else float(sigma_on_m)
    k = np.maximum(np.asarray(k_m, dtype=float), 0.0)
    return _out(inverse_variance_weight(s_on**2, calibration.alc_variance_m2(k)), k_m)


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
    """σ_ON of the ``inverse-variance`` rule (m); None: the calibration's."""
    sigma_alc_m: float | None = None
    """f_ALC's own error beyond K²/4 (m) for the ``inverse-variance`` rule; None: the calibration's
    σ_ALC(K). With both σ given no calibration is read."""
    calibration_path: str | None = None
    """The calibration file of the ``inverse-variance`` rule; None: the shipped one."""

    def __post_init__(self) -> None:
        if self.rule not in RULES:
            raise ValueError(f"unknown fusion rule {self.rule!r} (want one of {', '.join(RULES)})")

    @property
    def needs_calibration(self) -> bool:
        """Whether this rule reads a calibration file."""
        return self.rule == "inverse-variance" and (self.sigma_on_m is None or self.sigma_alc_m is None)

    def w_alc(self, k_m: ArrayLike, calibration: Calibration | None = None) -> NDArray[np.float64] | float:
        """w_ALC at K (scalar or array); the inverse-variance rule takes its σ from the config or ``calibration``."""
        if self.rule == "linear":
            return w_alc_linear(k_m, self.k_max_m)
        if self.rule == "exp":
            return w_alc_exp(k_m, self.k0_m)
        if self.sigma_on_m is not None and self.sigma_alc_m is not None:
            return w_alc_inverse_variance(k_m, self.sigma_on_m, self.sigma_alc_m)
        if calibration is None:
            raise ValueError("the inverse-variance rule needs a calibration (or sigma_on_m and sigma_alc_m)")
        if self.sigma_alc_m is not None:  # σ_ON from the calibration, a constant f_ALC error
            return w_alc_inverse_variance(k_m, calibration.sigma_on_m, self.sigma_alc_m)
        return w_alc_calibrated(k_m, calibration, self.sigma_on_m)


@dataclass(frozen=True)
class ResolvedFusion:
    """The rule ALCON really runs, after :func:`resolve_fusion`."""

    config: FusionConfig
    """The config; its rule is ``linear`` after a fallback."""
    calibration: Calibration | None
    """The calibration the rule reads, if any."""
    status: CalibrationStatus | None
    """What loading the calibration found; None when the rule needs none."""

    @property
    def fallback(self) -> bool:
        """Whether the calibrated rule was asked for but ``linear`` runs."""
        return self.status is not None and self.status.calibration is None

    def w_alc(self, k_m: ArrayLike) -> NDArray[np.float64] | float:
        return self.config.w_alc(k_m, self.calibration)


def resolve_fusion(config: FusionConfig, warn: bool = True) -> ResolvedFusion:
    """``config`` with its calibration loaded; a missing, corrupt or edited calibration gives the
    ``linear`` rule and one :class:`~alcon.learning.calibration.CalibrationWarning` per process."""
    if not config.needs_calibration:
        return ResolvedFusion(config, None, None)
    status = calibration_or_fallback(None if config.calibration_path is None else Path(config.calibration_path), warn=warn)
    if status.calibration is None:
        return ResolvedFusion(replace(config, rule="linear"), None, status)
    return ResolvedFusion(config, status.calibration, status)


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
