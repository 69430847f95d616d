"""The learned planners ``alc`` and ``alcon`` on a hand-drawn map (SPEC §10, §11).

The map (51 x 161 cells) is a known corridor, rows 21..29 x cols 40..120, open at both ends, so its
two frontiers are the columns 40 (west) and 120 (east). The robot stands at (25, 80).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")

from alcon.learning.fusion import FusionConfig  # noqa: E402
from alcon.planners.learned import (  # noqa: E402
    Alcon,
    LearnedAlc,
    LearnedOn,  # noqa: E402
    snap_to_frontier,
)
from alcon.planners.tfp import TrainingFreePlanner  # noqa: E402
from alcon.planning.decision import Decision  # noqa: E402
from alcon.semantics.embeddings import TableSimilarity  # noqa: E402
from alcon.sim.observation import Observation  # noqa: E402
from alcon.sim.prior import Prior  # noqa: E402
from alcon.sim.robot import RobotModel  # noqa: E402
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid  # noqa: E402

ROBOT = (25, 80)


def xy(cell: tuple[float, float]) -> tuple[float, float]:
    return ((cell[1] + 0.5) * 0.1, (cell[0] + 0.5) * 0.1)


def decision(pred_cell: tuple[float, float], k_m: float = 1.0) -> Decision:
    cells = np.full((51, 161), UNKNOWN, dtype=np.uint8)
    cells[20, 39:122] = OCCUPIED
    cells[30, 39:122] = OCCUPIED
    cells[21:30, 40:121] = FREE
    grid = Grid.from_cells(cells)
    prior = Prior(grid, (xy(pred_cell),), (k_m,))
    obs = Observation(grid, (slice(0, 51), slice(0, 161)), ROBOT, xy(ROBOT), 0.0, (), ("toilet",), prior, 5,
                      np.array([ROBOT]), np.full(grid.shape, np.inf))
    return Decision(obs, RobotModel())


def test_snap_takes_the_frontier_cell_nearest_the_point() -> None:
    d = decision((25, 130))
    assert snap_to_frontier(d, np.array([23.0, 137.0])).cell == (23, 120)
    assert snap_to_frontier(d, np.array([28.0, 2.0])).cell == (28, 40)


def test_alc_goes_to_the_frontier_nearest_the_predicted_pvp() -> None:
    planner = LearnedAlc()
    for pred, side in (((25, 132), 120), ((25, 28), 40)):
        d = decision(pred)
        p, points = planner.point(d)
        assert p is not None and np.hypot(*(p - pred)) * 0.1 < 0.5  # the shipped f_ALC finds the disk
        assert points["p_ALC"] == pytest.approx(tuple(d.obs.internal.cell_to_world(p)))
        choice = planner.choose(d)
        assert choice.cell is not None and choice.cell[1] == side and choice.points_xy == points


def test_alcon_falls_back_to_on_when_alc_is_outside_the_map() -> None:
    # A prediction far beyond the map: f_ALC's point lies outside it, so ALCON uses ON alone,
    # whatever the weight says.
    on = LearnedOn(tfp=TrainingFreePlanner(similarity=TableSimilarity({})))
    planner = Alcon(on=on, fusion=FusionConfig(rule="linear"))
    d = decision((25, 400))
    planner.reset(d.obs, np.random.default_rng(0))
    assert planner.w_alc > 0.8  # K = 1 m: the linear rule trusts the prior
    assert planner.alc.point(d) == (None, {})
    p_on, on_points = on.point(d)
    assert p_on is not None
    choice = planner.choose(d)
    assert choice.subgoal == snap_to_frontier(d, p_on)
    assert "p_ALC" not in choice.points_xy and choice.points_xy["p"] == on_points["p_ON"]


def test_alcon_with_full_weight_follows_alc() -> None:
    on = LearnedOn(tfp=TrainingFreePlanner(similarity=TableSimilarity({})))
    planner = Alcon(on=on, fusion=FusionConfig(rule="linear"))
    d = decision((25, 28), k_m=0.0)
    planner.reset(d.obs, np.random.default_rng(0))
    assert planner.w_alc == 1.0
    choice = planner.choose(d)
    assert choice.cell is not None and choice.cell[1] == 40
    assert choice.points_xy["p"] == pytest.approx(choice.points_xy["p_ALC"])


def test_alcon_weighs_by_its_calibration(tmp_path) -> None:
    from alcon.learning.calibration import calibration_document, calibration_table, write_calibration
    from alcon.learning.weights import read_sidecar

    # 40 decisions at K = 1 m with p_ON off by (2, 0) and p_ALC by (0.5, 0.5): σ²_ON = 2 and
    # σ²_ALC = 0.25 = K²/4 (no excess); w = 2 / 2.25 at the episode's K = 1 m.
    n = 40
    table = calibration_table([1.0] * n, [(2.0, 0.0)] * n, [(0.5, 0.5)] * n, range(n), [5.0] * n, ((0.5, 2.0),))
    models = {kind: {"sha256": read_sidecar(kind)["sha256"]} for kind in ("on", "alc")}
    path = write_calibration(tmp_path / "c.json", calibration_document(table, {"models": models}))
    on = LearnedOn(tfp=TrainingFreePlanner(similarity=TableSimilarity({})))
    planner = Alcon(on=on, fusion=FusionConfig(calibration_path=str(path)))
    d = decision((25, 28), k_m=1.0)
    planner.reset(d.obs, np.random.default_rng(0))
    assert planner.fusion.rule == "inverse-variance"
    assert planner.w_alc == pytest.approx(2 / 2.25)
    choice = planner.choose(d)
    p_on, p_alc = np.array(choice.points_xy["p_ON"]), np.array(choice.points_xy["p_ALC"])
    assert choice.points_xy["p"] == pytest.approx(tuple(planner.w_alc * p_alc + (1 - planner.w_alc) * p_on))
