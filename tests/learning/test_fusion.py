"""fusion.py: w_ALC(K) rules and the fallback of SPEC §11."""

from __future__ import annotations

import numpy as np
import pytest

from alcon.learning.calibration import Calibration, CalibrationBin
from alcon.learning.fusion import FusionConfig, fuse, inverse_variance_weight, w_alc_exp, w_alc_inverse_variance, w_alc_linear

# σ_ON = 3 m; f_ALC's excess δ = +0.1 m² at K = 1 m, −2 m² at K = 5 m
CALIBRATION = Calibration(3.0, (CalibrationBin(0.5, 2.0, 50, 1.0, 0.25, 0.6, 0.1), CalibrationBin(4.0, 6.0, 50, 5.0, 6.25, 2.1, -2.0)),
                          "0" * 64, "hand", {})


def test_fuse_weights_and_falls_back() -> None:
    p_on, p_alc = np.array([0.0, 0.0]), np.array([10.0, 20.0])
    np.testing.assert_allclose(fuse(p_on, p_alc, 0.25), [2.5, 5.0])
    np.testing.assert_allclose(fuse(p_on, p_alc, 0.25, valid_on=False), p_alc)
    np.testing.assert_allclose(fuse(p_on, p_alc, 0.25, valid_alc=False), p_on)
    np.testing.assert_allclose(fuse(None, p_alc, 0.0), p_alc)
    np.testing.assert_allclose(fuse(p_on, [np.nan, 1.0], 0.9), p_on)
    assert fuse(p_on, p_alc, 0.5, valid_on=False, valid_alc=False) is None
    assert fuse(None, None, 0.5) is None


@pytest.mark.parametrize(
    "cfg",
    [FusionConfig(), FusionConfig(rule="linear"), FusionConfig(rule="exp"), FusionConfig(sigma_on_m=1.5, sigma_alc_m=0.1),
     FusionConfig(sigma_on_m=0.5), FusionConfig(sigma_alc_m=0.3)],
)
def test_w_alc_is_monotone_non_increasing_in_k(cfg: FusionConfig) -> None:
    k = np.linspace(0.0, 12.0, 241)
    w = np.asarray(cfg.w_alc(k, CALIBRATION))
    assert np.all(np.diff(w) <= 1e-12)
    assert np.all((w >= 0) & (w <= 1))


def test_the_calibrated_rule_by_hand() -> None:
    # K = 3 m: δ = 0.1 − 2.1·(2/4) = −0.95, σ²_ALC = 2.25 − 0.95 = 1.3, w = 9 / 10.3
    assert FusionConfig().w_alc(3.0, CALIBRATION) == pytest.approx(9 / 10.3)
    # a constant f_ALC error instead of the table's: 9 / (9 + 2.25 + 0.09)
    assert FusionConfig(sigma_alc_m=0.3).w_alc(3.0, CALIBRATION) == pytest.approx(9 / 11.34)
    assert inverse_variance_weight([1.0, 0.0], [3.0, 0.0]) == pytest.approx([0.25, 0.5])


def test_rule_values() -> None:
    assert w_alc_linear(3.0, 6.0) == pytest.approx(0.5)
    assert w_alc_linear(9.0, 6.0) == 0.0
    assert w_alc_exp(2.0, 2.0) == pytest.approx(np.exp(-1))
    assert w_alc_inverse_variance(2.0, 1.0, 0.0) == pytest.approx(0.5)  # σ²_ON = K²/4
    assert w_alc_inverse_variance(0.0, 0.0, 0.0) == 0.5
    assert isinstance(FusionConfig(rule="exp").w_alc(1.0), float)
    with pytest.raises(ValueError):
        FusionConfig(rule="nope")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        FusionConfig().w_alc(1.0)  # inverse-variance needs a calibration or both σ
    assert FusionConfig(sigma_on_m=1.0, sigma_alc_m=0.0).w_alc(2.0) == pytest.approx(0.5)
