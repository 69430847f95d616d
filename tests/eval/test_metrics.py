"""SPL, SoftSPL and bootstrap CIs on hand-made episodes (SPEC §5, Anderson et al. 2018)."""

from __future__ import annotations

import numpy as np
import pytest

from alcon.eval.metrics import BOOTSTRAP_RESAMPLES, bootstrap_ci, paired_delta, soft_spl, spl


@pytest.mark.parametrize(
    ("success", "shortest", "path", "expected"),
    [
        (True, 5.0, 10.0, 0.5),
        (True, 5.0, 5.0, 1.0),
        (True, 5.0, 4.0, 1.0),  # a path shorter than l (cell rounding) counts as l
        (True, 4.0, 16.0, 0.25),
        (False, 5.0, 10.0, 0.0),
        (False, 5.0, 5.0, 0.0),
        (True, 0.0, 3.0, 1.0),  # already at the goal
    ],
)
def test_spl(success: bool, shortest: float, path: float, expected: float) -> None:
    assert spl(success, shortest, path) == pytest.approx(expected)


@pytest.mark.parametrize(
    ("dtg", "shortest", "path", "expected"),
    [
        (0.0, 5.0, 10.0, 0.5),  # reached: same as SPL
        (2.5, 5.0, 10.0, 0.25),  # half way: (1 - 2.5/5) * 5/10
        (1.0, 4.0, 2.0, 0.75),  # short path: (1 - 1/4) * 4/4
        (6.0, 5.0, 10.0, 0.0),  # ended farther than it started: clipped at 0
        (5.0, 5.0, 0.0, 0.0),  # never moved
    ],
)
def test_soft_spl(dtg: float, shortest: float, path: float, expected: float) -> None:
    assert soft_spl(dtg, shortest, path) == pytest.approx(expected)


def test_mean_spl_of_hand_made_episodes() -> None:
    episodes = [(True, 5.0, 10.0), (False, 3.0, 20.0), (True, 4.0, 4.0), (True, 6.0, 8.0)]
    values = [spl(*e) for e in episodes]
    assert values == pytest.approx([0.5, 0.0, 1.0, 0.75])
    assert np.mean(values) == pytest.approx(0.5625)


def test_bootstrap_ci_contains_the_mean_and_is_deterministic() -> None:
    values = [0.5, 0.0, 1.0, 0.75, 0.2, 0.9, 0.0, 0.6]
    lo, hi = bootstrap_ci(values, np.random.default_rng(42))
    assert lo < np.mean(values) < hi
    assert 0.0 <= lo and hi <= 1.0
    assert (lo, hi) == bootstrap_ci(values, np.random.default_rng(42))
    assert (lo, hi) != bootstrap_ci(values, np.random.default_rng(43))


def test_bootstrap_ci_equals_the_percentiles_of_resampled_means() -> None:
    values = np.array([0.1, 0.4, 0.8, 0.3, 0.9])
    lo, hi = bootstrap_ci(values, np.random.default_rng(1))
    rng = np.random.default_rng(1)
    means = values[rng.integers(0, 5, size=(BOOTSTRAP_RESAMPLES, 5))].mean(axis=1)
    assert (lo, hi) == pytest.approx(tuple(np.quantile(means, [0.025, 0.975])))
    # The bootstrap CI of a mean has about the normal-theory width: 2 * 1.96 * s / sqrt(n).
    half = 1.96 * values.std() / np.sqrt(len(values))
    assert hi - lo == pytest.approx(2 * half, rel=0.2)


def test_bootstrap_ci_of_a_constant_is_that_constant() -> None:
    assert bootstrap_ci([0.3] * 7, np.random.default_rng(0)) == pytest.approx((0.3, 0.3))


def test_bootstrap_ci_level() -> None:
    values = np.linspace(0, 1, 30)
    lo95, hi95 = bootstrap_ci(values, np.random.default_rng(0))
    lo50, hi50 = bootstrap_ci(values, np.random.default_rng(0), level=0.5)
    assert lo95 < lo50 < 0.5 < hi50 < hi95


def test_bootstrap_ci_of_nothing_is_nan() -> None:
    lo, hi = bootstrap_ci([], np.random.default_rng(0))
    assert np.isnan(lo) and np.isnan(hi)


def test_paired_delta_of_identical_arrays_is_zero() -> None:
    a = [0.5, 0.0, 1.0, 0.75]
    delta, (lo, hi) = paired_delta(a, list(a), np.random.default_rng(0))
    assert delta == 0.0
    assert (lo, hi) == (0.0, 0.0)


def test_paired_delta_is_the_mean_difference_and_pairs_episodes() -> None:
    a = np.array([0.6, 0.2, 0.9, 0.4, 0.7])
    b = a - 0.1  # b is worse by exactly 0.1 on every episode
    delta, (lo, hi) = paired_delta(a, b, np.random.default_rng(0))
    assert delta == pytest.approx(0.1)
    # Paired: the per-episode difference is constant, so the CI collapses on it, although the
    # unpaired spread of a and b is wide.
    assert (lo, hi) == pytest.approx((0.1, 0.1))
    d2, (lo2, hi2) = paired_delta([1.0, 0.0, 0.5], [0.0, 0.0, 0.5], np.random.default_rng(0))
    assert d2 == pytest.approx(1 / 3)
    # Resampled means take 0, 1/3, 2/3 or 1; P(0) = (2/3)^3 = 0.30 and P(1) = 1/27 = 0.037 both
    # exceed 2.5%, so the percentile CI is [0, 1].
    assert lo2 == pytest.approx(0.0) and hi2 == pytest.approx(1.0)
