"""``alcon render`` and the episode drawing shared with the Gymnasium env."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from alcon.cli import main
from alcon.errors import AlconError
from alcon.viz import render
from alcon.planners.registry import PLANNER_NAMES
from alcon.eval.runner import RunConfig, episode_spec, run_episode, scene_for
from alcon.planning.decision import Decision
from alcon.sim.simulation import Simulation

HOME = "procedural:0"


@pytest.fixture(scope="module")
def episode():
    config = RunConfig((HOME,), 0)
    return config, episode_spec(config, 0)


def test_gif_has_one_frame_per_decision_plus_the_end(episode, tmp_path):
    config, spec = episode
    out = tmp_path / "ep.gif"
    result = render.render_episode(config, spec, "nf", out)
    assert result.path == out and out.is_file()
    assert result.frames == result.row["decisions"] + 1
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == result.frames
    # The rendered episode is the benchmark's: same row as a plain run (but the wall clock).
    plain = run_episode(config, spec, "nf")
    assert {k: v for k, v in result.row.items() if k != "decision_ms_median"} == {
        k: v for k, v in plain.items() if k != "decision_ms_median"
    }
    assert [p.name for p in tmp_path.iterdir()] == ["ep.gif"]  # no temporary file left


def test_png_is_the_final_frame(episode, tmp_path):
    config, spec = episode
    out = tmp_path / "ep.png"
    result = render.render_episode(config, spec, "oracle", out, max_px=300)
    assert result.frames == 1
    with Image.open(out) as png:
        assert png.format == "PNG" and png.mode == "RGB"
        assert png.size[1] <= 300 + render.EpisodeCanvas.TITLE_PX + render.EpisodeCanvas.LEGEND_PX


def test_frames_have_one_size_and_show_the_layers(episode):
    config, spec = episode
    states, row = render.record_episode(config, spec, "rf")
    assert len(states) == row["decisions"] + 1
    assert [s.decision for s in states] == list(range(row["decisions"] + 1))
    assert states[-1].final and states[-1].subgoal is None and not any(s.final for s in states[:-1])
    scene = scene_for(spec.workspace, config.furnish_seed)
    prior = spec.prior(scene)
    canvas = render.EpisodeCanvas(scene, spec, prior, "rf", render.episode_crop(scene, spec, prior, states))
    first, last = canvas.draw(states[0]), canvas.draw(states[-1])
    assert first.shape == last.shape and first.dtype == np.uint8 and first.shape[2] == 3
    colours = {tuple(c) for c in last.reshape(-1, 3)}
    assert render.PATH in colours and render.KNOWN_OCCUPIED in colours and render.PRIOR in colours
    assert render.TARGET in colours and render.ROBOT in colours
    assert render.FRONTIER in {tuple(c) for c in first.reshape(-1, 3)}
    assert "rf | decision" in canvas.title(states[-1]) and ("success" in canvas.title(states[-1])) == bool(row["success"])


def test_cell_to_pixel_puts_the_robot_where_it_is(episode):
    config, spec = episode
    scene = scene_for(spec.workspace, config.furnish_seed)
    canvas = render.EpisodeCanvas(scene, spec, spec.prior(scene), "x", max_px=400)
    h, w = scene.grid.shape
    assert canvas.cell_px((0, 0)) == pytest.approx([0.5 * canvas.scale, (h - 0.5) * canvas.scale])
    assert canvas.cell_px((h - 1, w - 1)) == pytest.approx([(w - 0.5) * canvas.scale, 0.5 * canvas.scale])
    centre = scene.grid.cell_to_world((3, 4))
    assert canvas.world_px(centre) == pytest.approx(canvas.cell_px((3, 4)))


def test_score_overlay_from_the_planner(episode):
    config, spec = episode
    scene = scene_for(spec.workspace, config.furnish_seed)
    sim = Simulation(scene, spec, config.episode, np.random.default_rng(0))
    sim.scan()
    decision = Decision(sim.observation())
    shape = scene.grid.shape

    class WithArray:
        score_map = np.full(shape, 200, np.uint8)

    class WithMethod:
        def score_map(self, d):
            return np.full(d.cells.shape, 255, np.uint8)  # the decision's window

    class Without:
        pass

    assert (render._score_of(WithArray(), decision, shape) == 200).all()
    full = render._score_of(WithMethod(), decision, shape)
    assert full.shape == shape and full.max() == 255 and full.min() == 0
    assert render._score_of(Without(), decision, shape) is None
    canvas = render.EpisodeCanvas(scene, spec, sim.prior, "x")
    plain = canvas.draw(render.snapshot(sim, decision, None))
    hot = canvas.draw(render.snapshot(sim, decision, None, score=full))
    assert not np.array_equal(plain, hot)


def test_write_frames_refuses_other_formats(tmp_path):
    frame = np.zeros((4, 4, 3), np.uint8)
    with pytest.raises(AlconError, match="gif or .png"):
        render.write_frames(tmp_path / "a.jpg", [frame])
    with pytest.raises(AlconError, match="does not exist"):
        render.write_frames(tmp_path / "no" / "a.png", [frame])


def test_cli_render(tmp_path, capsys):
    out = tmp_path / "r.png"
    assert main(["render", "--workspace", HOME, "--planner", "nf", "--seed", "0", "--out", str(out), "--k-min", "1", "--k-max", "1"]) == 0
    assert out.is_file() and "nf:" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, message",
    [
        (["--planner", "nope"], "unknown planner"),
        (["--planner", "rf,nf"], "one planner"),
        (["--out", "{tmp}/r.jpg"], ".gif or .png"),
        (["--out", "{tmp}/missing/r.gif"], "does not exist"),
        (["--workspace", "{tmp}/none.yaml"], "not found"),
        (["--episode", "-1"], "--episode"),
        (["--k-min", "4", "--k-max", "1"], "k-min"),
    ],
)
def test_cli_render_errors_are_one_line_exit_2(tmp_path, capsys, args, message):
    base = {"--workspace": HOME, "--planner": "rf", "--seed": "0", "--out": str(tmp_path / "r.gif")}
    for k, v in zip(args[::2], args[1::2]):
        base[k] = v.format(tmp=tmp_path)
    argv = ["render"] + [x for kv in base.items() for x in kv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


# ----------------------------------------------------------------------------------------- benchmark figures


def _rows():
    rows = []
    for planner, base in (("rf", 0.2), ("nf", 0.5)):
        for i, k in enumerate([0.6, 0.9, 1.5, 3.0, 3.9, 5.0, 6.0, 0.3]):
            rows.append({"episode": i, "planner": planner, "k_m": k, "spl": base + 0.01 * i})
    return rows


def _summary():
    from alcon.eval.summary import build_summary

    header = {"episodes": 8, "workspaces": ["procedural:0"], "budget": {"decisions": 60, "path_m": 150.0}, "prior_failure_rate": 0.0}
    rows = [dict(r, success=1, soft_spl=r["spl"], dtg_m=0.0, path_m=10.0, decisions=5, decision_ms_median=1.0) for r in _rows()]
    return build_summary(header, ("rf", "nf"), rows), rows


def test_k_bins_group_episodes_by_k():
    pytest.importorskip("matplotlib")
    from alcon.eval.figures import k_bin_table

    table = k_bin_table(("rf", "nf"), _rows())
    assert [c["n"] for c in table["rf"]] == [2, 1, 2, 2]  # 0.3 m is outside; 6.0 m falls in the closed last bin
    assert table["nf"][0]["spl"] == pytest.approx(0.505)
    assert table["rf"][0]["ci_lo"] <= table["rf"][0]["spl"] <= table["rf"][0]["ci_hi"]


def test_the_spl_axis_fits_the_bands():
    from alcon.eval.figures import band_ylim

    # Bands between 0.30 and 0.41 give an axis from 0.25 to 0.46; NaN (an empty bin) is ignored.
    lo, hi = band_ylim([np.array([0.30, np.nan]), np.array([0.41, 0.35])])
    assert (lo, hi) == (pytest.approx(0.25), pytest.approx(0.46))
    # Clipped to [0, 1.05]; nothing finite falls back to the whole range.
    assert band_ylim([np.array([0.02, 1.03])]) == (0.0, 1.05)
    assert band_ylim([np.array([np.nan])]) == (0.0, 1.05)


def test_benchmark_figures_are_written(tmp_path):
    pytest.importorskip("matplotlib")
    from alcon.eval.figures import write_benchmark_figures

    summary, rows = _summary()
    figures = write_benchmark_figures(tmp_path, summary, rows)
    assert [name for _, name in figures] == ["spl_bar.png", "spl_vs_k.png"]
    for _, name in figures:
        with Image.open(tmp_path / name) as im:
            assert im.format == "PNG" and im.size[0] > 300
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spl_bar.png", "spl_vs_k.png"]


def test_figures_without_matplotlib_raise_import_error_for_the_report(monkeypatch, tmp_path):
    from alcon.eval import figures, report

    def missing(module, extra):
        raise AlconError(f"this feature needs the optional dependency '{module}'; install it with: pip install 'alcon[{extra}]'")

    monkeypatch.setattr(figures, "require", missing)
    summary, rows = _summary()
    with pytest.raises(ImportError, match=r"alcon\[viz\]"):
        figures.write_benchmark_figures(tmp_path, summary, rows)
    summary.update(alcon_version="0", seed=0, k_range_m=[0.5, 6.0], n_targets=1, rf_decisions=5)
    text = report.write_report(tmp_path, summary, rows).read_text()
    assert "png" not in text and "| rf |" in text


@pytest.mark.slow
@pytest.mark.parametrize("planner", PLANNER_NAMES)
def test_rendering_does_not_change_the_episode(episode, tmp_path, planner):
    """The overlay reads the planner's score map on copies of its random streams."""
    config, spec = episode
    result = render.render_episode(config, spec, planner, tmp_path / "ep.png")
    plain = run_episode(config, spec, planner)
    drop = lambda row: {k: v for k, v in row.items() if k != "decision_ms_median"}  # noqa: E731
    assert drop(result.row) == drop(plain)
