"""The Gymnasium env ``alcon/LDALC-v0`` and its shared-data siblings (SPEC §13 "Gymnasium")."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from alcon.envs import ldalc as alcon_env  # noqa: E402
from alcon.errors import AlconError  # noqa: E402
from alcon.eval.runner import RunConfig, episode_spec, run_episode  # noqa: E402
from alcon.planners.episode import Step  # noqa: E402
from alcon.planning.decision import Subgoal  # noqa: E402
from alcon.sim.episodes import EpisodeConfig  # noqa: E402
from alcon.world.grid import FREE, OCCUPIED, UNKNOWN  # noqa: E402

HOMES = ["procedural:0", "procedural:1"]


def make(**kwargs):
    kwargs.setdefault("workspaces", HOMES)
    kwargs.setdefault("score_map", "none")
    return gym.make(alcon_env.ENV_ID, **kwargs)


def rollout(env, seed, policy):
    obs, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        steps += 1
        if terminated or truncated:
            return total, steps, terminated, truncated, info


def no_warnings(fn, *args, **kwargs) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn(*args, **kwargs)
    assert [str(w.message) for w in caught] == []


# ----------------------------------------------------------------------------------------- registry


def test_every_id_is_registered_and_registration_is_idempotent():
    assert alcon_env.ENV_IDS == ("alcon/LDALC-v0", "alcon/LDALC-Apartments-v0", "alcon/LDALC-Buildings-v0")
    for env_id in alcon_env.ENV_IDS:
        assert gym.registry[env_id].entry_point == "alcon.envs.ldalc:LdAlcEnv"
    assert gym.registry[alcon_env.APARTMENTS_ID].kwargs == {"subset": "apartments"}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "Overriding environment" would be a warning
        assert alcon_env.register_envs() is True


def test_module_colon_id_form_imports_and_makes():
    env = gym.make("alcon.envs.ldalc:alcon/LDALC-v0", workspaces=HOMES, score_map="none")
    assert isinstance(env.unwrapped, alcon_env.LdAlcEnv)


# ----------------------------------------------------------------------------------------- checkers


@pytest.mark.slow
def test_check_env_passes_on_the_procedural_id_with_its_defaults():
    env = gym.make(alcon_env.ENV_ID, render_mode="rgb_array")
    no_warnings(check_env, env.unwrapped)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [alcon_env.APARTMENTS_ID, alcon_env.BUILDINGS_ID])
def test_check_env_passes_on_the_shared_data_ids(env_id, monkeypatch, shared_workspaces):
    monkeypatch.setenv(alcon_env.DATA_DIR_ENV, str(shared_workspaces.parent))
    env = gym.make(env_id, render_mode="rgb_array")
    subset = "apartments" if env_id == alcon_env.APARTMENTS_ID else "buildings"
    assert all(f"/workspaces/{subset}/" in w for w in env.unwrapped.workspaces)
    check_env(env.unwrapped)
    total, steps, terminated, truncated, info = rollout(env, 3, lambda _o: env.action_space.sample())
    assert terminated or truncated


def test_check_env_passes_with_a_score_map_and_warmup():
    score = lambda obs: np.full(obs.internal.shape, 7, np.uint8)  # noqa: E731
    env = make(score_map=score, rf_warmup=True, render_mode="rgb_array", window_cells=64)
    no_warnings(check_env, env.unwrapped)


def test_stable_baselines3_env_checker_finds_nothing_to_warn_about():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = alcon_env.LdAlcEnv(HOMES, score_map="none", window_cells=48)
    no_warnings(sb3_checker.check_env, env, warn=True)


@pytest.fixture
def one_torch_thread():
    """A net this small gains nothing from threads, and they slow to a crawl on a loaded machine."""
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_stable_baselines3_ppo_trains_on_the_env(one_torch_thread):
    sb3 = pytest.importorskip("stable_baselines3")
    env = alcon_env.LdAlcEnv(HOMES, score_map="none", window_cells=48, rf_warmup=True)
    model = sb3.PPO("MultiInputPolicy", env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps == 256
    obs, _ = env.reset(seed=0)
    action, _state = model.predict(obs, deterministic=True)
    assert model.policy.action_space.shape == (2,)
    assert action.shape == (2,) and env.action_space.contains(action)


# ----------------------------------------------------------------------------------------- data folders


def test_shared_ids_without_data_raise_a_clear_alcon_error(monkeypatch, tmp_path):
    monkeypatch.delenv(alcon_env.DATA_DIR_ENV, raising=False)
    with pytest.raises(AlconError, match="ALCON_DATA_DIR"):
        gym.make(alcon_env.APARTMENTS_ID)
    monkeypatch.setenv(alcon_env.DATA_DIR_ENV, str(tmp_path))
    with pytest.raises(AlconError, match="buildings"):
        gym.make(alcon_env.BUILDINGS_ID)


def test_workspaces_kwarg_overrides_the_shared_folder(monkeypatch):
    monkeypatch.delenv(alcon_env.DATA_DIR_ENV, raising=False)
    env = gym.make(alcon_env.APARTMENTS_ID, workspaces=["procedural:5"], score_map="none")
    assert env.unwrapped.workspaces == ("procedural:5",)


def test_bad_options_are_refused():
    with pytest.raises(AlconError, match="render_mode"):
        alcon_env.LdAlcEnv(HOMES, render_mode="ansi")  # gym.make would wrap "human" in HumanRendering
    with pytest.raises(AlconError, match="window_cells"):
        make(window_cells=255)
    with pytest.raises(AlconError, match="action_scale_m"):
        make(action_scale_m=0.0)
    with pytest.raises(AlconError, match="score_map"):
        make(score_map="magic")
    with pytest.raises(AlconError, match="k-min"):
        make(k_min=3.0, k_max=1.0)


# ----------------------------------------------------------------------------------------- spaces and dynamics


def test_spaces_and_the_robot_centred_window():
    env = make(n_targets=2, window_cells=128)
    obs, info = env.reset(seed=11)
    assert obs["internal_map"].shape == (1, 128, 128) and obs["internal_map"].dtype == np.uint8
    assert obs["score_map"].shape == (1, 128, 128)
    assert obs["pvp"].shape == (4,) and obs["k"].shape == (2,)
    assert env.observation_space.contains(obs)
    assert env.action_space.shape == (2,) and (env.action_space.low == -1).all() and (env.action_space.high == 1).all()
    assert env.unwrapped.action_scale_m == pytest.approx(6.4)  # half of 128 cells of 0.1 m
    sim = env.unwrapped.sim
    image = obs["internal_map"][0]
    assert image[64, 64] == 255  # the robot's cell is free, mapped by the start scan
    assert set(np.unique(image)) <= {0, 128, 255}
    r, c = sim.cell
    full = sim.internal.grid.cells
    rows, cols = full.shape
    code = {FREE: 255, UNKNOWN: 128, OCCUPIED: 0}
    for dr, dc in [(-3, 5), (10, -7), (0, 0), (-40, 33), (60, -60)]:
        rr, cc = r + dr, c + dc
        expected = code[int(full[rr, cc])] if 0 <= rr < rows and 0 <= cc < cols else 128
        assert image[64 + dr, 64 + dc] == expected
    x, y = sim.world_xy
    assert obs["pose"][:2] == pytest.approx([x, y], abs=1e-4)
    assert -math.pi <= obs["pose"][2] < math.pi + 1e-6
    spec = env.unwrapped.episode_spec
    assert obs["pvp"] == pytest.approx(np.array([t.pred_xy for t in spec.targets]).reshape(-1), abs=1e-4)
    assert obs["k"] == pytest.approx([t.k_m for t in spec.targets], abs=1e-5)
    assert info["decisions"] == 0 and info["path_m"] == 0.0 and info["dtg_m"] == pytest.approx(spec.shortest_m)


def test_reset_with_the_same_seed_gives_the_same_episode_and_steps():
    a, b = make(), make()
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    assert a.unwrapped.episode_spec == b.unwrapped.episode_spec
    rng = np.random.default_rng(0)
    for _ in range(6):
        act = rng.uniform(-0.4, 0.4, size=2).astype(np.float32)
        ra, rb = a.step(act), b.step(act)
        for k in oa:
            np.testing.assert_array_equal(ra[0][k], rb[0][k])
        assert ra[1:4] == rb[1:4]
        if ra[2] or ra[3]:
            break
    c = make()
    c.reset(seed=6)
    assert c.unwrapped.episode_spec != a.unwrapped.episode_spec


def test_options_pin_the_workspace():
    env = make()
    env.reset(seed=1, options={"workspace": "procedural:1"})
    assert env.unwrapped.episode_spec.workspace == "procedural:1"


def test_zero_action_scans_in_place_and_two_in_a_row_stop_the_episode():
    env = make()
    env.reset(seed=2)
    sim = env.unwrapped.sim
    cell, path = sim.cell, sim.path_m
    obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
    assert sim.cell == cell and sim.path_m == path and info["decisions"] == 1
    assert reward == 0.0 and info["subgoal_xy"] == pytest.approx(tuple(sim.world_xy))
    assert not (terminated or truncated or info["stopped"])
    *_, terminated, truncated, info = env.step(np.zeros(2, np.float32))
    assert truncated and not terminated and info["stopped"] and info["decisions"] == 2


def test_the_action_is_an_offset_in_units_of_action_scale_m_clipped_to_one():
    """(0.5, -0.25) at 2 m per unit, (1, -0.5) at 1 m and (4, -0.5) at 1 m (clipped to (1, -0.5))
    all aim 1 m along x and -0.5 m along y: the same subgoal and the same drive."""
    ends = []
    for scale, action in [(2.0, (0.5, -0.25)), (1.0, (1.0, -0.5)), (1.0, (4.0, -0.5))]:
        env = make(action_scale_m=scale)
        env.reset(seed=4)
        start = env.unwrapped.sim.world_xy
        _obs, _r, _te, _tr, info = env.step(np.array(action, np.float32))
        ends.append((info["subgoal_xy"], info["path_m"], env.unwrapped.sim.cell))
        assert math.dist(info["subgoal_xy"], start + (1.0, -0.5)) < 0.5  # a reachable cell near the aim
    assert ends[0] == ends[1] == ends[2]


def test_actions_are_snapped_to_a_reachable_cell_and_driven():
    env = make()
    obs, _ = env.reset(seed=4)
    for _ in range(5):
        obs, _r, terminated, truncated, info = env.step(np.array([0.25, -0.15], np.float32))
        sim = env.unwrapped.sim
        assert info["subgoal_xy"] is not None
        assert sim.scene.traversable[sim.cell]
        if terminated or truncated:
            break
    assert info["path_m"] > 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_rollouts_end_by_termination_or_truncation_within_the_budget(seed):
    env = make()
    env.action_space.seed(seed)
    total, steps, terminated, truncated, info = rollout(env, seed, lambda _o: env.action_space.sample())
    assert terminated != truncated
    assert steps == info["decisions"] <= 60
    if truncated:
        assert info["decisions"] >= 60 or info["path_m"] >= 150.0 or info["stopped"]
    else:
        assert info["success"] and info["dtg_m"] == 0.0
    with pytest.raises(AlconError, match="reset"):
        env.step(np.zeros(2, np.float32))


def test_the_return_is_progress_shaping_plus_the_episode_spl():
    """Shaping telescopes: return = w·(1 − d_T/ℓ) + S·ℓ/max(p, ℓ)."""
    w = 0.25
    env = make(progress_weight=w)
    scale = env.unwrapped.action_scale_m
    for seed in range(4):

        def toward_pvp(obs):
            return np.clip((obs["pvp"][:2] - obs["pose"][:2]) / scale, -1, 1)

        total, _steps, terminated, _truncated, info = rollout(env, seed, toward_pvp)
        ell = info["shortest_m"]
        expected = w * (1 - info["dtg_m"] / ell) + (info["spl"] if terminated else 0.0)
        assert total == pytest.approx(expected, abs=1e-9)
        assert info["spl"] == (pytest.approx(ell / max(info["path_m"], ell)) if terminated else 0.0)


def test_rf_warmup_takes_the_protocols_first_decisions():
    env = make(rf_warmup=True)
    _obs, info = env.reset(seed=3)
    assert info["decisions"] == env.unwrapped.config.rf_decisions == 5
    assert info["path_m"] > 0 and not info["success"]


# ----------------------------------------------------------------------------------------- benchmark replay

RUN = RunConfig(tuple(HOMES), seed=5)


def benchmark_subgoals(planner: str, episode: int, run: RunConfig = RUN) -> tuple[object, list[Subgoal | None]]:
    """The benchmark's row and the subgoals its planner chose after phase 1."""
    steps: list[Step] = []
    row = run_episode(run, episode_spec(run, episode), planner, trace=steps.append)
    assert steps.pop().final
    return row, [s.choice.subgoal for s in steps if s.choice is not None and s.decision.obs.decision >= run.episode.rf_decisions]


def replay(goals: list[Subgoal | None], episode: int, run: RunConfig = RUN, **env_kwargs) -> tuple[int, bool, bool, dict]:
    """Drive the env through benchmark episode ``episode`` of ``run`` with actions aimed at ``goals``."""
    env = alcon_env.LdAlcEnv(run.workspaces, rf_warmup=True, score_map="none", **env_kwargs)
    _obs, info = env.reset(options={"benchmark": (run, episode)})
    assert info["decisions"] == 5
    steps = 0
    for goal in goals:
        sim = env.sim
        if goal is None:
            action = np.zeros(2)
        else:
            action = (sim.scene.grid.cell_to_world(goal.cell) - sim.world_xy) / env.action_scale_m
        assert np.abs(action).max() <= 1.0  # every subgoal lies within the action's reach
        _obs, _reward, terminated, truncated, info = env.step(action.astype(np.float32))
        steps += 1
        if terminated or truncated:
            break
    return steps, terminated, truncated, info


@pytest.mark.parametrize(
    ("planner", "episode"),
    [("rf", 4), ("rf", 1), ("nf", 1)],  # rf 4 runs out of path, rf 1 and nf 1 succeed
)
def test_the_env_replays_a_benchmark_episode(planner, episode):
    row, goals = benchmark_subgoals(planner, episode)
    assert goals and all(g is None or g.look_at_xy is None for g in goals)  # the env's subgoals face the unknown side
    steps, terminated, truncated, info = replay(goals, episode)
    assert steps == len(goals)
    assert (info["path_m"], info["decisions"], int(info["success"])) == (row.path_m, row.decisions, row.success)
    assert terminated == bool(row.success) and truncated == (not row.success)
    assert (row.success, row.decisions) == {("rf", 4): (0, 19), ("rf", 1): (1, 16), ("nf", 1): (1, 14)}[(planner, episode)]


MAPPED_RUN = RunConfig(tuple(HOMES), seed=5, episode=EpisodeConfig(prior_model="mapped"))


def test_the_mapped_prior_env_resets_and_steps():
    env = make(prior="mapped")
    assert env.unwrapped.config == EpisodeConfig(prior_model="mapped")
    obs, _ = env.reset(seed=3)
    spec = env.unwrapped.episode_spec
    assert spec.prior_model == "mapped" and spec.traversal is not None
    assert obs["k"] == pytest.approx([t.k_m for t in spec.targets], abs=1e-5)  # the route's K, not a U[0.5, 6] draw
    assert obs["pvp"] == pytest.approx(np.array(spec.traversal.predictions_xy).reshape(-1), abs=1e-4)
    assert env.observation_space.contains(obs)
    obs, _reward, terminated, truncated, info = env.step(np.array([0.2, -0.1], np.float32))
    assert env.observation_space.contains(obs) and info["decisions"] == 1
    # Each draw has its own route noise: two resets give two different drifts.
    env.reset(seed=4)
    assert env.unwrapped.episode_spec.traversal != spec.traversal
    no_warnings(check_env, make(prior="mapped", window_cells=64).unwrapped)  # a reset seed gives one drift


def test_the_mapped_prior_env_replays_a_benchmark_episode():
    pytest.importorskip("torch", reason="alc needs the 'learn' extra")
    row, goals = benchmark_subgoals("alc", 0, MAPPED_RUN)
    rigid, _ = benchmark_subgoals("alc", 0)
    assert (row.decisions, rigid.decisions) == (16, 17)  # alc reads the prior: the models' episodes differ
    assert row.prior_model == "mapped" and row.travel_m is not None
    steps, terminated, truncated, info = replay(goals, 0, MAPPED_RUN, prior="mapped")
    assert steps == len(goals)
    assert (info["path_m"], info["decisions"], int(info["success"])) == (row.path_m, row.decisions, row.success)
    assert terminated == bool(row.success)


def test_a_benchmark_seed_alone_uses_the_envs_workspaces_and_episode_config():
    a = alcon_env.LdAlcEnv(RUN.workspaces, score_map="none")
    a.reset(seed=123, options={"benchmark": (5, 2)})
    assert a.episode_spec == episode_spec(RUN, 2)
    b = alcon_env.LdAlcEnv(RUN.workspaces, score_map="none")
    b.reset(options={"benchmark": (RUN, 2)})
    np.testing.assert_array_equal(a.sim.internal.grid.cells, b.sim.internal.grid.cells)  # the same start scan


def test_bad_benchmark_options_are_refused():
    env = alcon_env.LdAlcEnv(RUN.workspaces, score_map="none")
    with pytest.raises(AlconError, match="episode index"):
        env.reset(options={"benchmark": (5, -1)})
    with pytest.raises(AlconError, match="must be"):
        env.reset(options={"benchmark": 5})
    with pytest.raises(AlconError, match="RunConfig or an int seed"):
        env.reset(options={"benchmark": ("5", 0)})
    with pytest.raises(AlconError, match="episode=run.episode"):
        env.reset(options={"benchmark": (RunConfig(RUN.workspaces, 5, EpisodeConfig(n_targets=2)), 0)})


# ----------------------------------------------------------------------------------------- score maps and rendering


def test_score_map_modes():
    env = make(score_map="none")
    obs, _ = env.reset(seed=0)
    assert not obs["score_map"].any()
    env = make(score_map=lambda o: np.full(o.internal.shape, 9, np.uint8))
    obs, _ = env.reset(seed=0)
    inside = obs["internal_map"] != 128  # known cells lie inside the map
    assert (obs["score_map"][inside] == 9).all()


def test_tfp_score_map_with_an_explicit_similarity():
    pytest.importorskip("alcon.semantics.score_map")
    from alcon.semantics.embeddings import TableSimilarity

    env = make(score_map="auto", similarity=TableSimilarity({}, default=0.5))
    assert env.unwrapped._score_mode == "tfp"
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    if env.unwrapped.sim.detector.all:
        assert obs["score_map"].max() > 0


def test_render_rgb_array_has_a_fixed_size_within_an_episode():
    env = make(render_mode="rgb_array")
    env.reset(seed=1)
    first = env.render()
    assert first.ndim == 3 and first.shape[2] == 3 and first.dtype == np.uint8
    env.step(np.array([0.15, 0.15], np.float32))
    second = env.render()
    assert second.shape == first.shape and not np.array_equal(first, second)
    quiet = make()
    quiet.reset(seed=1)
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert quiet.render() is None
