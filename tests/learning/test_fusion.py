"""fusion.py: w_ALC(K) rules and the fallback of SPEC §11."""

from __future__ import annotations

import numpy as np
import pytest

from alcon.learning.fusion import FusionConfig, fuse, w_alc_exp, w_alc_inverse_variance, w_alc_linear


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
    [FusionConfig(), FusionConfig(rule="linear"), FusionConfig(rule="exp"), FusionConfig(sigma_on_m=1.5, sigma_alc_m=0.1)],
)
def test_w_alc_is_monotone_non_increasing_in_k(cfg: FusionConfig) -> None:
    k = np.linspace(0.0, 12.0, 241)
    w = np.asarray(cfg.w_alc(k, 0.05, 0.04))
    assert np.all(np.diff(w) <= 1e-12)
    assert np.all((w >= 0) & (w <= 1))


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
        FusionConfig().w_alc(1.0)  # inverse-variance needs σ
