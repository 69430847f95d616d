"""Fixtures of the eval tests."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from functools import partial

import pytest

from alcon.eval.rows import EpisodeRow

ROW = EpisodeRow(
    episode=0, planner="rf", workspace="procedural:0", seed=0, start_x=1.25, start_y=2.5, start_yaw=-1.0,
    target_id=3, target_label="toilet", target_x=4.0, target_y=5.0, target_size_x=0.4, target_size_y=0.6, furnish_seed=None,
    pvp_x=3.5, pvp_y=4.5, k_m=1.0, pred_x=3.0, pred_y=4.0, prior_failed=0, n_targets=1,
    shortest_m=8.0, path_m=10.0, success=1, spl=0.8, soft_spl=0.8, dtg_m=0.0, decisions=7, decision_ms_median=1.5,
)
"""A consistent row: l = 8 m, p = 10 m, success, so SPL = SoftSPL = 0.8."""


@pytest.fixture(scope="session")
def make_row() -> Callable[..., EpisodeRow]:
    """``make_row(**fields)``: :data:`ROW` with those fields changed."""
    return partial(replace, ROW)
