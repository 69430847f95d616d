"""``alcon render`` and the episode drawing shared with the Gymnasium env."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from PIL import Image

from alcon.cli import main
from alcon.errors import AlconError
from alcon.eval.runner import RunConfig, episode_scene, episode_spec, run_episode, scene_for
from alcon.planners.registry import PLANNER_NAMES
from alcon.planning.decision import Decision
from alcon.sim.episodes import EpisodeConfig, EpisodeSpec
from alcon.sim.prior import Prior
from alcon.sim.scene import Scene
from alcon.sim.simulation import Simulation
from alcon.viz import render
from alcon.world.change import ChangeConfig
from alcon.world.grid import FREE, OCCUPIED, Grid

HOME = "procedural:0"


@pytest.fixture(scope="module")
def episode():
    config = RunConfig((HOME,), 0)
    return config, episode_spec(config, 0)


def scanned(config: RunConfig, spec: EpisodeSpec) -> tuple[Scene, Simulation]:
    """The episode's scene and its simulation after the start scan."""
    scene = scene_for(spec.workspace, config.furnish_seed, config.robot)
    sim = Simulation(scene, spec, config.episode, np.random.default_rng(0))
    sim.scan()
    return scene, sim


def test_gif_has_one_frame_per_decision_plus_the_end(episode, tmp_path):
    config, spec = episode
    out = tmp_path / "ep.gif"
    result = render.render_episode(config, spec, "nf", out)
    assert result.path == out and out.is_file()
    assert result.frames == result.row.decisions + 1
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == result.frames
    # The rendered episode is the benchmark's: same row as a plain run (but the wall clock).
    plain = run_episode(config, spec, "nf")
    assert replace(result.row, decision_ms_median=0.0) == replace(plain, decision_ms_median=0.0)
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
    assert len(states) == row.decisions + 1
    assert [s.decision for s in states] == list(range(row.decisions + 1))
    assert states[-1].final and states[-1].subgoal is None and not any(s.final for s in states[:-1])
    scene = scene_for(spec.workspace, config.furnish_seed, config.robot)
    prior = spec.prior(scene)
    canvas = render.EpisodeCanvas(scene, spec, prior, "rf", render.episode_crop(scene, spec, prior, states))
    first, last = canvas.draw(states[0]), canvas.draw(states[-1])
    assert first.shape == last.shape and first.dtype == np.uint8 and first.shape[2] == 3
    colours = {tuple(c) for c in last.reshape(-1, 3)}
    assert render.PATH in colours and render.KNOWN_OCCUPIED in colours and render.PRIOR in colours
    assert render.TARGET in colours and render.ROBOT in colours
    assert render.FRONTIER in {tuple(c) for c in first.reshape(-1, 3)}
    assert "rf | decision" in canvas.title(states[-1]) and ("success" in canvas.title(states[-1])) == bool(row.success)


def test_cell_to_pixel_puts_the_robot_where_it_is(episode):
    config, spec = episode
    scene = scene_for(spec.workspace, config.furnish_seed, config.robot)
    canvas = render.EpisodeCanvas(scene, spec, spec.prior(scene), "x", max_px=400)
    h, w = scene.grid.shape
    assert canvas.cell_px((0, 0)) == pytest.approx([0.5 * canvas.scale, (h - 0.5) * canvas.scale])
    assert canvas.cell_px((h - 1, w - 1)) == pytest.approx([(w - 0.5) * canvas.scale, 0.5 * canvas.scale])
    centre = scene.grid.cell_to_world((3, 4))
    assert canvas.world_px(centre) == pytest.approx(canvas.cell_px((3, 4)))


def test_score_overlay_is_cropped_and_drawn(episode):
    config, spec = episode
    scene, sim = scanned(config, spec)
    decision = Decision(sim.observation(), scene.robot)
    score = np.zeros(scene.grid.shape, np.uint8)
    score[sim.cell] = 200  # the robot's cell is inside the known window
    hot_state = render.snapshot(sim, decision, None, score=score)
    assert hot_state.score is not None and hot_state.score.shape == hot_state.internal.shape
    r0, c0 = hot_state.offset
    assert hot_state.score[sim.cell[0] - r0, sim.cell[1] - c0] == 200 and int(hot_state.score.sum()) == 200
    canvas = render.EpisodeCanvas(scene, spec, sim.prior, "x")
    plain = canvas.draw(render.snapshot(sim, decision, None))
    assert not np.array_equal(plain, canvas.draw(hot_state))


def test_frames_carry_the_planners_declared_score_map(episode):
    config, spec = episode
    states, _ = render.record_episode(config, spec, "rf")
    assert all(s.score is None for s in states)  # the random-frontier planner has none
    pytest.importorskip("sentence_transformers")  # TFP's label similarities
    states, _ = render.record_episode(config, spec, "tfp")
    assert all(s.score is not None and s.score.shape == s.internal.shape for s in states)
    assert max(int(s.score.max()) for s in states) > 0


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
    for k, v in zip(args[::2], args[1::2], strict=True):
        base[k] = v.format(tmp=tmp_path)
    argv = ["render"] + [x for kv in base.items() for x in kv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


@pytest.mark.slow
@pytest.mark.parametrize("planner", PLANNER_NAMES)
def test_rendering_does_not_change_the_episode(episode, tmp_path, planner):
    """The overlay reads the planner's declared score map, which leaves its random streams alone."""
    if planner in ("on", "alc", "alcon", "alcon+"):
        pytest.importorskip("torch", reason="learned planners need the 'learn' extra")
    if planner in ("tfp", "on", "alcon", "alcon+"):
        pytest.importorskip("sentence_transformers", reason="semantic planners need the 'semantic' extra")
    config, spec = episode
    result = render.render_episode(config, spec, planner, tmp_path / "ep.png")
    plain = run_episode(config, spec, planner)
    assert replace(result.row, decision_ms_median=0.0) == replace(plain, decision_ms_median=0.0)


def test_overlay_draws_prior_walls_where_only_the_prior_has_them(episode):
    """A hand-made prior: the truth moved 3 cells along +x. Where only the prior is occupied the
    overlay shows PRIOR_WALL, where both are BOTH_WALL, where only the truth is TRUE_WALL."""
    config, spec = episode
    scene = scene_for(spec.workspace, config.furnish_seed, config.robot)
    truth = scene.grid.cells == OCCUPIED
    moved = np.full_like(scene.grid.cells, FREE)
    moved[:, 3:] = scene.grid.cells[:, :-3]
    prior = Prior(Grid(moved, scene.grid.frame), spec.prior(scene).predictions_xy, spec.prior(scene).k_m)
    sim = Simulation(scene, spec, config.episode, np.random.default_rng(0))
    sim.scan()
    state = render.snapshot(sim, None, None)  # no frontiers: every cell shows the map layers
    overlay = render.EpisodeCanvas(scene, spec, prior, "x", overlay_prior=True)._raster(state)
    plain = render.EpisodeCanvas(scene, spec, prior, "x")._raster(state)
    prior_wall = moved == OCCUPIED
    assert (prior_wall & ~truth).any() and (prior_wall & truth).any() and (truth & ~prior_wall).any()
    assert (overlay[prior_wall & ~truth] == render.PRIOR_WALL).all()
    assert (overlay[prior_wall & truth] == render.BOTH_WALL).all()
    assert (overlay[truth & ~prior_wall] == render.TRUE_WALL).all()
    assert (overlay[~prior_wall & ~truth] != render.PRIOR_WALL).any(axis=-1).all()
    # Without the overlay the prior's walls are not drawn, and the internal map is
    assert not (plain == render.PRIOR_WALL).all(axis=-1).any()
    assert (plain == render.KNOWN_FREE).all(axis=-1).any() and not (overlay == render.KNOWN_FREE).all(axis=-1).any()


def test_cli_render_overlays_a_mapped_prior_and_its_routes(tmp_path, capsys):
    pixels = {}
    for prior in ("mapped", "rigid"):
        out = tmp_path / f"{prior}.png"
        argv = ["render", "--workspace", HOME, "--planner", "rf", "--seed", "0", "--prior", prior, "--overlay-prior", "--out", str(out)]
        assert main(argv) == 0 and "rf:" in capsys.readouterr().out
        with Image.open(out) as png:
            pixels[prior] = np.asarray(png.convert("RGB")).reshape(-1, 3)

    def count(prior, colour):
        return int((pixels[prior] == colour).all(axis=1).sum())

    swatch = 10 * 10  # each legend entry's square
    for prior in ("mapped", "rigid"):
        assert all(count(prior, c) > swatch for c in (render.PRIOR_WALL, render.BOTH_WALL, render.TRUE_WALL))
    # Only a mapped prior has an earlier route: the rigid picture holds just the legend's swatch of it.
    assert count("rigid", render.ROUTE_ESTIMATED) == swatch and count("mapped", render.ROUTE_ESTIMATED) > 5 * swatch


def test_overlay_crop_holds_the_earlier_route():
    mapped = RunConfig((HOME,), 0, EpisodeConfig(prior_model="mapped"))
    spec = episode_spec(mapped, 0)
    scene = scene_for(spec.workspace, mapped.furnish_seed, mapped.robot)
    prior = spec.prior(scene)
    r0, r1, c0, c1 = render.episode_crop(scene, spec, prior, [], overlay_prior=True)
    for poses in (spec.traversal.true_poses, spec.traversal.estimated_poses):
        cells = scene.grid.world_to_cell(np.array([p[:2] for p in poses]))
        assert (cells[:, 0] >= r0).all() and (cells[:, 0] < r1).all() and (cells[:, 1] >= c0).all() and (cells[:, 1] < c1).all()


def test_changed_world_marks_closed_doors_and_moved_objects():
    """Procedural home 0, episode 0 at change rate 0.4 closes 2 doors (17 cells), moves 4 objects
    and removes 2: the door cells show DOOR_CLOSED over the scanned map, every moved or removed
    object's boxes are drawn in MOVED and a removed box is crossed at its centre."""
    config = RunConfig((HOME,), 0, EpisodeConfig(change=ChangeConfig(rate=0.4)))
    spec = episode_spec(config, 0)
    record = spec.change
    assert record is not None and record.n_doors_closed == 2 and len(record.closed_cells) == 17
    assert [m.new_bounds_xy is None for m in record.objects] == [False, False, False, False, True, True]
    scene = episode_scene(spec, config.episode, config.furnish_seed, config.robot)
    sim = Simulation(scene, spec, config.episode, np.random.default_rng(0))
    sim.scan()
    state = render.snapshot(sim, None, None)
    canvas = render.EpisodeCanvas(scene, spec, spec.prior(scene_for(HOME, config.furnish_seed, config.robot)), "x")
    raster = canvas._raster(state)
    doors = record.closed_cells
    assert (raster[doors[:, 0], doors[:, 1]] == render.DOOR_CLOSED).all()
    assert (raster == render.DOOR_CLOSED).all(axis=-1).sum() == len(np.unique(doors, axis=0))
    assert (scene.grid.cells[doors[:, 0], doors[:, 1]] == OCCUPIED).all()  # the truth is the world now
    image = np.asarray(canvas._map_image(state))
    moved = (image == render.MOVED).all(axis=-1)
    for m in record.objects:
        for bounds in (m.old_bounds_xy, m.new_bounds_xy):
            if bounds is None:
                continue
            u0, v0, u1, v1 = (int(round(v)) for v in canvas._box_px(bounds))
            assert moved[max(v0 - 2, 0) : v1 + 3, max(u0 - 2, 0) : u1 + 3].any()
        if m.new_bounds_xy is None:
            u0, v0, u1, v1 = canvas._box_px(m.old_bounds_xy)
            u, v = int((u0 + u1) / 2), int((v0 + v1) / 2)
            assert moved[v - 1 : v + 2, u - 1 : u + 2].any()  # the cross meets at the centre
    assert canvas.legend[-1] == render.CHANGE_LEGEND
    frame = canvas.draw(state)
    plain = render.EpisodeCanvas(scene, replace(spec, change=None), canvas.prior, "x")
    assert render.CHANGE_LEGEND not in plain.legend
    assert frame.shape[0] == plain.draw(state).shape[0] + render.EpisodeCanvas.LEGEND_PX
    assert not (plain._raster(state) == render.DOOR_CLOSED).all(axis=-1).any()


def test_a_registered_prior_is_drawn_over_the_internal_map(episode):
    """A choice's registrations (``alcon+reg``) reach the frame: the used one's window cells are
    REGISTERED, the faint one's a blend, and its disk and PVP are drawn; a legend line names them."""
    from alcon.planners.registered import CandidateRegistration
    from alcon.planning.prior_registration import Registration

    config, spec = episode
    scene, sim = scanned(config, spec)
    r, c = sim.cell
    walls = np.array([[r + 5, c + k] for k in range(-3, 4)])
    faint = np.array([[r - 5, c + k] for k in range(-3, 4)])

    def registration(cells: np.ndarray) -> Registration:
        return Registration((0.0, 0.0), 0.0, 0.0, 0.0, np.eye(3) * 1e-4, 1.0, len(cells), 0.0, 0.0, True, True, cells)

    x, y = scene.grid.cell_to_world((r + 10, c + 10))  # 1.4 m from the robot, which is drawn over all
    shown = (CandidateRegistration(registration(walls), True, (float(x), float(y)), 1.0, False),
             CandidateRegistration(registration(faint), False, (0.0, 0.0), 2.0, False),
             CandidateRegistration(None, False, (0.0, 0.0), 2.0, False))
    views = render.registered_views(shown)
    assert [v.used for v in views] == [True, False]  # the one without a pose shows nothing
    state = render.snapshot(sim, None, None, registered=views)
    canvas = render.EpisodeCanvas(scene, spec, sim.prior, "alcon+reg", registered=True)
    raster = canvas._raster(state)
    r0, _, c0, _ = canvas.crop
    assert (raster[walls[:, 0] - r0, walls[:, 1] - c0] == render.REGISTERED).all()
    plain = canvas._raster(render.snapshot(sim, None, None))
    blend = np.rint(0.55 * plain[faint[:, 0] - r0, faint[:, 1] - c0] + 0.45 * np.asarray(render.REGISTERED))
    assert (raster[faint[:, 0] - r0, faint[:, 1] - c0] == blend).all()
    assert canvas.legend[-1] == render.REGISTERED_LEGEND
    image = np.asarray(canvas._map_image(state))
    u, v = (int(round(p)) for p in canvas.world_px((x, y)))
    assert (image[v - 1 : v + 2, u - 1 : u + 2] == render.REGISTERED).all(axis=-1).any()  # the PVP's plus


def test_the_tracked_prior_around_the_robot_is_drawn(episode):
    """The window of a route choice's tracking registration (``Choice.tracking``) reaches the
    frame in TRACKED; a frame without one shows none."""
    config, spec = episode
    scene, sim = scanned(config, spec)
    r, c = sim.cell
    walls = np.array([[r + 4, c + k] for k in range(-2, 3)])
    canvas = render.EpisodeCanvas(scene, spec, sim.prior, "alcon+reg", registered=True)
    r0, _, c0, _ = canvas.crop
    raster = canvas._raster(render.snapshot(sim, None, None, tracked=walls))
    assert (raster[walls[:, 0] - r0, walls[:, 1] - c0] == render.TRACKED).all()
    assert not (canvas._raster(render.snapshot(sim, None, None)) == render.TRACKED).all(axis=-1).any()
    # After the hand-over, a disk the tracking placed is drawn without a registration: ring and plus.
    from alcon.planners.registered import CandidateRegistration

    x, y = scene.grid.cell_to_world((r + 10, c + 10))
    views = render.registered_views((CandidateRegistration(None, False, (float(x), float(y)), 1.0, False, tracked=True),
                                     CandidateRegistration(None, False, (0.0, 0.0), 2.0, False)))
    assert len(views) == 1 and views[0].tracked and not len(views[0].cells)
    image = np.asarray(canvas._map_image(render.snapshot(sim, None, None, registered=views)))
    u, v = (int(round(p)) for p in canvas.world_px((x, y)))
    assert (image[v - 1 : v + 2, u - 1 : u + 2] == render.TRACKED).all(axis=-1).any()
