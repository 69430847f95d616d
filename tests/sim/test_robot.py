"""One robot model for the sensor, success regions, detection and recognition (SPEC §2, §3).

The corridor is that of ``test_episodes``: 12 x 100 cells with a one-cell wall all round and a
refrigerator filling rows 4..7, cols 95..98 (its west face at x = 9.5 m). A cell in column c has
its centre at x = (c + 0.5) * 0.1 m, so its distance to the face is 9.45 - 0.1 c m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alcon.sim.detection import DetectionConfig
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec, TargetSpec
from alcon.sim.robot import RobotModel
from alcon.sim.scene import Scene
from alcon.sim.sensor import FovConfig
from alcon.sim.simulation import Simulation
from alcon.world.grid import FREE, OCCUPIED, Grid
from alcon.world.workspace import Workspace, WorldObject

FRIDGE = WorldObject(0, "refrigerator", (9.7, 0.6), (0.4, 0.4))


def corridor() -> Workspace:
    cells = np.full((12, 100), FREE, dtype=np.uint8)
    cells[0, :] = cells[-1, :] = OCCUPIED
    cells[:, 0] = cells[:, -1] = OCCUPIED
    cells[4:8, 95:99] = OCCUPIED
    return Workspace("corridor", Grid.from_cells(cells), objects=(FRIDGE,))


def test_defaults_are_the_specs() -> None:
    robot = RobotModel()
    assert (robot.fov.range_m, robot.fov.fov_deg, robot.recognition_radius_m, robot.radius_m) == (3.2, 40.0, 1.6, 0.18)


def test_a_recognition_radius_beyond_the_fov_range_is_refused() -> None:
    with pytest.raises(ValueError, match="recognition radius"):
        RobotModel(fov=FovConfig(range_m=1.0))
    with pytest.raises(ValueError, match="robot radius"):
        RobotModel(radius_m=0.0)


def test_the_success_region_follows_the_recognition_radius() -> None:
    # 1.6 m: column 79 (1.55 m) is in, 78 (1.65 m) out; 1.0 m: column 85 (0.95 m) in, 84 (1.05 m) out.
    assert Scene(corridor()).success_region(0)[:, 1].min() == 79
    assert Scene(corridor(), RobotModel(recognition_radius_m=1.0)).success_region(0)[:, 1].min() == 85


def test_the_traversable_area_follows_the_robot_radius() -> None:
    # 0.18 m: rows 2..9 x cols 2..97, less rows 3..8 x cols 94..97 beside the fridge, 8 x 96 - 24.
    # 0.25 m: offsets closer than 0.25 m reach 2 cells straight and (1, 2) diagonally (0.224 m),
    # so rows 3..8 x cols 3..96, less rows 3..8 x cols 93..96: 6 x 94 - 24.
    assert Scene(corridor()).traversable.sum() == 8 * 96 - 24
    assert Scene(corridor(), RobotModel(radius_m=0.25)).traversable.sum() == 6 * 94 - 24


def spec_at(scene: Scene, start: tuple[int, int]) -> EpisodeSpec:
    """The robot at ``start`` facing east; the fridge is the target, its PVP the start."""
    x, y = scene.grid.cell_to_world(start)
    xy = (float(x), float(y))
    t = TargetSpec(0, FRIDGE.label, FRIDGE.center_xy, FRIDGE.size_xy, start, xy, 1.0, xy, 0.0, False)
    return EpisodeSpec(0, 0, "corridor", start, xy, 0.0, (t,), 0.0)


@pytest.mark.parametrize(("radius_m", "col", "success"), [(1.6, 79, True), (1.0, 79, False), (1.0, 85, True)])
def test_the_simulation_recognises_within_the_scenes_recognition_radius(radius_m: float, col: int, success: bool) -> None:
    scene = Scene(corridor(), RobotModel(recognition_radius_m=radius_m))
    sim = Simulation(scene, spec_at(scene, (5, col)), EpisodeConfig(), np.random.default_rng(0))
    sim.observe()  # facing east, down the corridor at the fridge
    assert sim.success is success


def test_the_simulations_detector_is_the_scenes_robots() -> None:
    robot = RobotModel(fov=FovConfig(range_m=2.0), detection=DetectionConfig(p_max=0.5))
    scene = Scene(corridor(), robot)
    sim = Simulation(scene, spec_at(scene, (5, 50)), EpisodeConfig(), np.random.default_rng(0))
    assert sim.detector.robot is robot


def test_expected_detection_probability() -> None:
    fixed = RobotModel(detection=DetectionConfig(detectability_sigma=0.0))
    # No factor: the one logistic. A 1 m diagonal has range 3 m; at 2.7 m p = 0.95 / (1 + e^-1) = 0.69451.
    assert fixed.expected_detection_probability(1.0, 2.7) == pytest.approx(0.69451, abs=1e-5)
    # With the default factor f = exp(0.3 z), the mean over f of
    # p = 0.95 / (1 + exp((r - min(clip(3 d, 0.8, 3.2) f, 3.2)) / 0.3)), against 400k draws.
    robot = RobotModel()
    f = np.exp(0.3 * np.random.default_rng(1).standard_normal(400_000))
    for diag_m, r_m in [(1.0, 2.7), (0.5, 2.5), (0.5, 1.0), (2.0, 3.1)]:
        range_m = np.minimum(min(max(3.0 * diag_m, 0.8), 3.2) * f, 3.2)
        expected = float(np.mean(0.95 / (1.0 + np.exp((r_m - range_m) / 0.3))))
        assert robot.expected_detection_probability(diag_m, r_m) == pytest.approx(expected, abs=2e-3)
    # A 0.5 m diagonal (range 1.5 m): the unknown factor makes a view from 2.5 m likelier to detect
    # than for the median object, 0.95 / (1 + e^3.333) = 0.0327 (some objects reach that far), and
    # one from 1 m less likely than 0.95 / (1 + e^-1.667) = 0.7991 (some are seen only closer).
    assert robot.expected_detection_probability(0.5, 2.5) > 0.0327 + 0.05
    assert robot.expected_detection_probability(0.5, 1.0) < 0.7991 - 0.03
    # Broadcasting: sizes down, distances across.
    table = robot.expected_detection_probability(np.array([[0.5], [1.0]]), np.array([1.0, 2.7]))
    assert table.shape == (2, 2) and table[1, 1] == pytest.approx(robot.expected_detection_probability(1.0, 2.7))
    assert math.isclose(float(table[0, 0]), float(robot.expected_detection_probability(0.5, 1.0)))
