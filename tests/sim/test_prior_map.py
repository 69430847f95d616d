"""``alcon maps prior`` and :func:`alcon.sim.prior.write_prior_map`: an episode's drifted prior as a ROS map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from alcon.cli import main
from alcon.errors import AlconError
from alcon.eval.runner import RunConfig, episode_spec, scene_for
from alcon.sim.episodes import EpisodeConfig
from alcon.sim.prior import check_prior_path, write_prior_map
from alcon.sim.robot import RobotModel
from alcon.world.map_io import read_ros_map, rosmap_to_grid


def test_write_prior_map_is_the_episodes_drifted_map(tmp_path: Path) -> None:
    out = tmp_path / "prior.yaml"
    spec = episode_spec(RunConfig(("procedural:3",), 7, EpisodeConfig(k_min_m=2.0, k_max_m=2.0)), 1)
    assert spec is not None and spec.targets[0].k_m == 2.0
    scene = scene_for("procedural:3", 0, RobotModel())
    result = write_prior_map(spec, scene, out)
    assert result.yaml_path == out and result.spec is spec
    assert out.is_file() and (tmp_path / "prior.pgm").is_file()
    back = rosmap_to_grid(read_ros_map(out))
    np.testing.assert_array_equal(back.cells, spec.prior(scene).grid.cells)
    assert back.frame.origin_xy == scene.grid.frame.origin_xy
    assert not np.array_equal(back.cells, scene.grid.cells)  # it is drifted
    text = result.describe()
    assert "episode 1 (seed 7)" in text and "predicted" in text and "K 2.00 m" in text


def test_the_output_must_be_a_yaml_in_an_existing_folder(tmp_path: Path) -> None:
    assert check_prior_path(tmp_path / "p.YML") == tmp_path / "p.YML"
    with pytest.raises(AlconError, match="name the output .yaml"):
        check_prior_path(tmp_path / "p.pgm")
    with pytest.raises(AlconError, match="folder does not exist"):
        check_prior_path(tmp_path / "missing" / "p.yaml")


def test_cli_prior(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "p.yaml"
    assert main(["maps", "prior", "--workspace", "procedural:1", "--seed", "3", "--out", str(out), "--k", "1.5"]) == 0
    assert "K 1.50 m" in capsys.readouterr().out and out.is_file()
    # The episode is the benchmark's: episode 0 of seed 3 on this one workspace, K fixed at 1.5 m.
    spec = episode_spec(RunConfig(("procedural:1",), 3, EpisodeConfig(k_min_m=1.5, k_max_m=1.5)), 0)
    assert spec is not None
    scene = scene_for("procedural:1", 0, RobotModel())
    np.testing.assert_array_equal(rosmap_to_grid(read_ros_map(out)).cells, spec.prior(scene).grid.cells)
    assert main(["maps", "prior", "--workspace", "procedural:1", "--seed", "3", "--out", str(tmp_path / "p.pgm")]) == 2
    assert main(["maps", "prior", "--workspace", "procedural:1", "--seed", "3", "--out", str(out), "--k", "-1"]) == 2
    assert main(["maps", "prior", "--workspace", "procedural:x", "--seed", "3", "--out", str(out)]) == 2
    assert main(["maps", "prior", "--workspace", "procedural:1", "--seed", "3", "--out", str(out), "--episode", "-1"]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 4 and all(e.startswith("alcon: error:") for e in errors)
