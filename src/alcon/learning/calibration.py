"""ALCON's calibration: how far each planner's proposed point lies from the true PVP (SPEC §11).

``alcon calibrate`` (:func:`alcon.eval.study.calibrate`) plays calibration episodes and records, at
every decision after phase 1 where the ``alcon`` planner proposes them, the ON point p_ON and the ALC
point p_ALC (:attr:`~alcon.planners.base.Choice.points_xy`) against the true PVP. This module is the
numpy part: the σ table from those errors, the file with its provenance and hash, loading it back
(checked), and σ²_ALC(K) for the inverse-variance rule of :mod:`alcon.learning.fusion`.

**Errors.** Per axis, in metres, about the true PVP: σ = sqrt(mean over decisions of (dx² + dy²)/2),
the RMS with any bias included, since the rule weighs squared error about the truth.

* σ_ON is pooled over every K: f_ON does not read the prior, so its error has no reason to depend on
  K [ours]. Each K bin's own σ_ON is kept in the table for the record.
* σ_ALC is measured per K bin (the bins of the run's K range: [lo, hi), the last one closed).

**How the table and K²/4 combine [ours].** p_ALC's error about the true PVP already holds the prior's
spread: a PVP uniform in the disk of radius K around the prediction is K²/4 per axis from it. So
the table stores, per bin, that spread (mean K²/4 of the bin's decisions) and the *excess* of the
measured variance over it, δ = σ²_ALC − mean K²/4: f_ALC's own share, which is negative where
f_ALC's point and the map pull toward the truth. The rule then uses

    σ²_ALC(K) = max over K' ≤ K of [K'²/4 + δ(K')],   floored at 0,

with δ interpolated linearly between the bins' mean K (constant beyond the outer ones). The K²/4
term is counted once, exactly; the running maximum (the least non-decreasing function above the
interpolated one) keeps σ²_ALC non-decreasing in K, so w_ALC(K) = σ²_ON / (σ²_ON + σ²_ALC(K)) is
non-increasing. Bins with fewer than :data:`MIN_BIN_DECISIONS` decisions are left out of the
interpolation.

**File** (``alcon.calibration/1``), written atomically::

    {"format": "alcon.calibration/1",
     "table": {"sigma_on_m": .., "n_on": .., "decisions": .., "episodes": ..,
               "bins": [{"lo_m", "hi_m", "n", "episodes", "k_mean_m", "prior_var_m2", "sigma_alc_m",
                         "excess_var_m2", "n_on", "sigma_on_m"}, ...],
               "by_explored_area": [{"lo_m2", "hi_m2", "n_on", "sigma_on_m", "n_alc", "sigma_alc_m"}, ...]},
     "provenance": {"alcon_version", "created_utc", "driver", "workspaces", "seed", "episodes",
                    "models": {"on": {"sha256"}, "alc": {"sha256"}}, ...},
     "sha256": "<of the canonical JSON of everything else>"}

The hash is that of ``json.dumps(doc without "sha256", sort_keys=True, separators=(",", ":"))``:
any edit of a value breaks it. The shipped file is ``weights/calibration.json`` beside the model
sidecars. :func:`load_calibration` refuses a missing, corrupt or edited file, and one measured with
other weights than the shipped ones (their sidecars' sha256). :func:`calibration_or_fallback` turns a
refusal into one :class:`CalibrationWarning` and None: ALCON then uses the ``linear`` rule.
"""

from __future__ import annotations

import hashlib
import json
import threading
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alcon._io import atomic_write_bytes, read_bytes
from alcon.errors import AlconError

FORMAT = "alcon.calibration/1"
SHIPPED_NAME = "calibration.json"
"""The shipped file's name in the package's ``weights/`` folder."""
MIN_BIN_DECISIONS: int = 30
"""A K bin needs this many decisions with a p_ALC to enter the interpolation [ours]."""
AREA_BINS: int = 3
"""Explored-area bins (equal counts) of the table's ``by_explored_area`` record."""


class CalibrationWarning(UserWarning):
    """The calibration could not be used; ALCON falls back to the ``linear`` rule."""


def axis_rms_m(errors_xy: ArrayLike) -> float:
    """Per-axis RMS of ``(n, 2)`` errors (m): sqrt(mean((dx² + dy²) / 2)); NaN without rows."""
    e = np.asarray(errors_xy, dtype=float).reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1)) / 2.0)) if len(e) else float("nan")


def _in_bins(k: NDArray[np.float64], bins: Sequence[tuple[float, float]]) -> list[NDArray[np.bool_]]:
    last = len(bins) - 1
    return [(k >= lo) & ((k <= hi) if i == last else (k < hi)) for i, (lo, hi) in enumerate(bins)]


def _finite(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def calibration_table(
    k_m: ArrayLike,
    on_error_xy: ArrayLike,
    alc_error_xy: ArrayLike,
    episode: ArrayLike,
    explored_m2: ArrayLike,
    bins: Sequence[tuple[float, float]],
) -> dict[str, Any]:
    """The σ table of one decision per row: its episode's K, p_ON − PVP and p_ALC − PVP (NaN rows
    where the planner had no such point), the episode index and the explored area.

    Undefined σ (an empty bin) are None, so the table is strict JSON.
    """
    k = np.asarray(k_m, dtype=float).reshape(-1)
    on = np.asarray(on_error_xy, dtype=float).reshape(-1, 2)
    alc = np.asarray(alc_error_xy, dtype=float).reshape(-1, 2)
    ep = np.asarray(episode, dtype=np.int64).reshape(-1)
    area = np.asarray(explored_m2, dtype=float).reshape(-1)
    if not len(k) == len(on) == len(alc) == len(ep) == len(area):
        raise ValueError("every per-decision array needs one row per decision")
    ok_on = np.isfinite(on).all(axis=1)
    ok_alc = np.isfinite(alc).all(axis=1)
    rows = []
    for (lo, hi), sel in zip(bins, _in_bins(k, bins), strict=True):
        a = sel & ok_alc
        prior = float(np.mean(k[a] ** 2 / 4.0)) if a.any() else float("nan")
        sigma = axis_rms_m(alc[a])
        rows.append({
            "lo_m": float(lo), "hi_m": float(hi), "n": int(a.sum()), "episodes": len(np.unique(ep[a])),
            "k_mean_m": _finite(float(np.mean(k[a])) if a.any() else float("nan")),
            "prior_var_m2": _finite(prior), "sigma_alc_m": _finite(sigma), "excess_var_m2": _finite(sigma**2 - prior),
            "n_on": int((sel & ok_on).sum()), "sigma_on_m": _finite(axis_rms_m(on[sel & ok_on])),
        })
    by_area = []
    if len(area):
        edges = np.quantile(area, np.linspace(0.0, 1.0, AREA_BINS + 1))
        for i, sel in enumerate(_in_bins(area, list(zip(edges[:-1], edges[1:], strict=True)))):
            by_area.append({
                "lo_m2": float(edges[i]), "hi_m2": float(edges[i + 1]),
                "n_on": int((sel & ok_on).sum()), "sigma_on_m": _finite(axis_rms_m(on[sel & ok_on])),
                "n_alc": int((sel & ok_alc).sum()), "sigma_alc_m": _finite(axis_rms_m(alc[sel & ok_alc])),
            })
    return {
        "sigma_on_m": _finite(axis_rms_m(on[ok_on])), "n_on": int(ok_on.sum()), "decisions": len(k),
        "episodes": len(np.unique(ep)), "bins": rows, "by_explored_area": by_area,
    }


def document_sha256(doc: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of ``doc`` without its ``sha256`` key."""
    body = {key: value for key, value in doc.items() if key != "sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def calibration_document(table: Mapping[str, Any], provenance: Mapping[str, Any]) -> dict[str, Any]:
    """The file's content: format, table, provenance and the hash of the three."""
    doc: dict[str, Any] = {"format": FORMAT, "table": dict(table), "provenance": dict(provenance)}
    doc["sha256"] = document_sha256(doc)
    return doc


def write_calibration(path: str | Path, doc: Mapping[str, Any]) -> Path:
    """Write a :func:`calibration_document` atomically (the folder is created first)."""
    path = Path(path)
    if path.suffix != ".json":
        raise AlconError("calibration file must end in .json", source=path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode())
    return path


@dataclass(frozen=True)
class CalibrationBin:
    """One K bin of the table, as the rule reads it."""

    lo_m: float
    """Bin start (m)."""
    hi_m: float
    """Bin end (m)."""
    n: int
    """Decisions with a p_ALC in the bin."""
    k_mean_m: float
    """Their mean K (m): where the bin's excess is placed for the interpolation."""
    prior_var_m2: float
    """Their mean K²/4 (m²): the prior's own per-axis spread."""
    sigma_alc_m: float
    """Measured per-axis RMS of p_ALC about the true PVP (m)."""
    excess_var_m2: float
    """σ²_ALC − mean K²/4 (m²): f_ALC's own share."""


@dataclass(frozen=True, eq=False)
class Calibration:
    """A checked calibration: σ_ON and the K bins of σ_ALC."""

    sigma_on_m: float
    """σ_ON, pooled over K (m)."""
    bins: tuple[CalibrationBin, ...]
    """The K bins with at least :data:`MIN_BIN_DECISIONS` decisions, in K order."""
    sha256: str
    """The file's hash."""
    source: str
    """Where it was read from."""
    document: Mapping[str, Any]
    """The whole file, provenance included."""

    def alc_variance_m2(self, k_m: ArrayLike) -> NDArray[np.float64] | float:
        """σ²_ALC(K) per axis (m²): the running maximum of K²/4 + δ(K), floored at 0 (module doc)."""
        k = np.maximum(np.asarray(k_m, dtype=float), 0.0)
        xs = np.array([b.k_mean_m for b in self.bins])
        ds = np.array([b.excess_var_m2 for b in self.bins])

        def raw(x: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.asarray(x * x / 4.0 + np.interp(x, xs, ds), dtype=float)

        # raw is convex on [0, x0], on each [x_i, x_i+1] and beyond: its maximum over [0, K] is at K
        # or at a break point below K.
        breaks = np.concatenate([[0.0], xs[xs > 0.0]])
        prefix = np.maximum.accumulate(raw(breaks))
        at = np.searchsorted(breaks, k, side="right") - 1
        out = np.maximum(np.maximum(raw(k), prefix[at]), 0.0)
        return float(out) if np.ndim(k_m) == 0 else out

    def sigma_alc_m(self, k_m: ArrayLike) -> NDArray[np.float64] | float:
        """σ_ALC(K) per axis (m)."""
        v = np.sqrt(self.alc_variance_m2(k_m))
        return float(v) if np.ndim(k_m) == 0 else v


def _shipped() -> Any:
    return resources.files("alcon.learning") / "weights" / SHIPPED_NAME


def _model_problem(provenance: Mapping[str, Any]) -> str | None:
    """Why the calibration does not fit the shipped weights, or None."""
    from alcon.learning.weights import read_sidecar

    models = provenance.get("models")
    for kind in ("on", "alc"):
        want = read_sidecar(kind).get("sha256")
        got = models.get(kind, {}).get("sha256") if isinstance(models, Mapping) else None
        if got != want:
            return f"calibration was measured with other {kind} weights (sha256 {str(got)[:12]}..., shipped {str(want)[:12]}...)"
    return None


def _parse(doc: Any, name: str) -> Calibration:
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise AlconError(f"not an {FORMAT} file", source=name)
    digest = document_sha256(doc)
    if digest != doc.get("sha256"):
        raise AlconError(
            f"calibration checksum mismatch (sha256 {digest[:12]}..., file says {str(doc.get('sha256'))[:12]}...): "
            "the file was edited or is corrupt",
            source=name,
        )
    try:
        table = doc["table"]
        sigma_on = float(table["sigma_on_m"])
        bins = tuple(
            CalibrationBin(float(b["lo_m"]), float(b["hi_m"]), int(b["n"]), float(b["k_mean_m"]), float(b["prior_var_m2"]),
                           float(b["sigma_alc_m"]), float(b["excess_var_m2"]))
            for b in table["bins"] if int(b["n"]) >= MIN_BIN_DECISIONS
        )
    except (KeyError, TypeError, ValueError) as err:
        raise AlconError(f"unusable calibration table ({type(err).__name__}: {err})", source=name) from None
    values = [sigma_on] + [v for b in bins for v in (b.k_mean_m, b.excess_var_m2)]
    if not bins or not np.all(np.isfinite(values)) or sigma_on < 0:
        raise AlconError(f"unusable calibration table (σ_ON {sigma_on}, {len(bins)} K bin(s) of >= {MIN_BIN_DECISIONS} decisions)",
                         source=name)
    if np.any(np.diff([b.k_mean_m for b in bins]) <= 0):
        raise AlconError("unusable calibration table (K bins out of order)", source=name)
    return Calibration(sigma_on, bins, digest, name, doc)


def load_calibration(path: str | Path | None = None, check_models: bool = True) -> Calibration:
    """The shipped calibration (``path`` None) or a file, checked; :class:`AlconError` otherwise.

    ``check_models``: refuse a calibration whose provenance names other weights than the shipped
    f_ON and f_ALC (the ones ``alcon`` runs).
    """
    res = _shipped() if path is None else Path(path)
    name = str(res)
    data = read_bytes(res, "calibration file")
    try:
        doc = json.loads(data)
    except ValueError as err:
        raise AlconError(f"unreadable calibration file ({' '.join(str(err).split())})", source=name) from None
    cal = _parse(doc, name)
    if check_models:
        problem = _model_problem(cal.document.get("provenance", {}))
        if problem is not None:
            raise AlconError(problem, source=name)
    return cal


@dataclass(frozen=True)
class CalibrationStatus:
    """What :func:`calibration_or_fallback` found."""

    calibration: Calibration | None
    """The checked calibration, or None: fall back to ``linear``."""
    source: str
    """The file it was (to be) read from."""
    problem: str | None
    """Why it is not used, or None."""


_warned: set[str] = set()
_warned_lock = threading.Lock()


def calibration_or_fallback(path: str | Path | None = None, warn: bool = True) -> CalibrationStatus:
    """:func:`load_calibration`, or a status without one and a single :class:`CalibrationWarning`
    per process and problem (every call re-reads and re-checks the file: a few kB)."""
    source = str(_shipped() if path is None else Path(path))
    try:
        return CalibrationStatus(load_calibration(path), source, None)
    except AlconError as err:
        problem = str(err)
    if warn:
        with _warned_lock:
            first = problem not in _warned
            _warned.add(problem)
        if first:
            warnings.warn(f"{problem}; alcon uses the linear w_ALC rule instead", CalibrationWarning, stacklevel=2)
    return CalibrationStatus(None, source, problem)
