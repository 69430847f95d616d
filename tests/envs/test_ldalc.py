"""The Gymnasium env ``alcon/LDALC-v0`` and its shared-data siblings (SPEC §13 "Gymnasium")."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from alcon.errors import AlconError  # noqa: E402
from alcon.eval import env as alcon_env  # noqa: E402
from alcon.world.grid import FREE  # noqa: E402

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


# ----------------------------------------------------------------------------------------- registry


def test_every_id_is_registered_and_registration_is_idempotent():
    for env_id in alcon_env.ENV_IDS:
        assert env_id in gym.registry
        assert gym.registry[env_id].entry_point == "alcon.envs.ldalc:LdAlcEnv"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "Overriding environment" would be a warning
        alcon_env.register_envs()


def test_module_colon_id_form_imports_and_makes():
    env = gym.make("alcon.envs.ldalc:alcon/LDALC-v0", workspaces=HOMES, score_map="none")
    assert isinstance(env.unwrapped, alcon_env.LdAlcEnv)


# ----------------------------------------------------------------------------------------- check_env


@pytest.mark.slow
def test_check_env_passes_on_the_procedural_id_with_its_defaults():
    env = gym.make(alcon_env.ENV_ID, render_mode="rgb_array")
    check_env(env.unwrapped)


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
    env = make(score_map=score, rf_warmup=True, render_mode="rgb_array")
    check_env(env.unwrapped)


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
    with pytest.raises(AlconError, match="score_map"):
        make(score_map="magic")
    with pytest.raises(AlconError, match="k-min"):
        make(k_min=3.0, k_max=1.0)


# ----------------------------------------------------------------------------------------- spaces and dynamics


def test_spaces_and_the_robot_centred_window():
    env = make(n_targets=2, window_cells=128)
    obs, info = env.reset(seed=11)
    assert obs["internal_map"].shape == (128, 128) and obs["internal_map"].dtype == np.uint8
    assert obs["pvp"].shape == (2, 2) and obs["k"].shape == (2,)
    assert env.observation_space.contains(obs)
    assert env.action_space.shape == (2,) and env.action_space.high[0] == pytest.approx(6.4)
    sim = env.unwrapped.sim
    assert obs["internal_map"][64, 64] == FREE  # the robot's cell, mapped by the start scan
    r, c = sim.cell
    full = sim.internal.grid.cells
    rows, cols = full.shape
    for dr, dc in [(-3, 5), (10, -7), (0, 0)]:
        rr, cc = r + dr, c + dc
        if 0 <= rr < rows and 0 <= cc < cols:
            assert obs["internal_map"][64 + dr, 64 + dc] == full[rr, cc]
    x, y = sim.world_xy
    assert obs["pose"][:2] == pytest.approx([x, y], abs=1e-4)
    assert -math.pi <= obs["pose"][2] < math.pi + 1e-6
    spec = env.unwrapped.episode_spec
    assert obs["pvp"] == pytest.approx(np.array([t.pred_xy for t in spec.targets]), abs=1e-4)
    assert obs["k"] == pytest.approx([t.k_m for t in spec.targets], abs=1e-5)
    assert info["decisions"] == 0 and info["path_m"] == 0.0 and info["dtg_m"] == pytest.approx(spec.shortest_m)


def test_reset_with_the_same_seed_gives_the_same_episode_and_steps():
    a, b = make(), make()
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    assert a.unwrapped.episode_spec == b.unwrapped.episode_spec
    rng = np.random.default_rng(0)
    for _ in range(6):
        act = rng.uniform(-5, 5, size=2).astype(np.float32)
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


def test_zero_action_scans_in_place_and_counts_a_decision():
    env = make()
    env.reset(seed=2)
    sim = env.unwrapped.sim
    cell, path = sim.cell, sim.path_m
    obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
    assert sim.cell == cell and sim.path_m == path and info["decisions"] == 1
    assert reward == 0.0 and info["subgoal_xy"] == pytest.approx(tuple(sim.world_xy))


def test_actions_are_snapped_to_a_reachable_cell_and_driven():
    env = make()
    obs, _ = env.reset(seed=4)
    for _ in range(5):
        obs, _r, terminated, truncated, info = env.step(np.array([3.0, -2.0], np.float32))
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
        assert info["decisions"] >= 60 or info["path_m"] >= 150.0
    else:
        assert info["success"] and info["dtg_m"] == 0.0
    with pytest.raises(AlconError, match="reset"):
        env.step(np.zeros(2, np.float32))


def test_the_return_is_progress_shaping_plus_the_episode_spl():
    """Shaping telescopes: return = w·(1 − d_T/ℓ) + S·ℓ/max(p, ℓ)."""
    w = 0.25
    env = make(progress_weight=w)
    for seed in range(4):

        def toward_pvp(obs):
            return np.clip(obs["pvp"][0] - obs["pose"][:2], -12.8, 12.8)

        total, _steps, terminated, _truncated, info = rollout(env, seed, toward_pvp)
        ell = info["shortest_m"]
        expected = w * (1 - info["dtg_m"] / ell) + (info["spl"] if terminated else 0.0)
        assert total == pytest.approx(expected, abs=1e-9)
        assert info["spl"] == (pytest.approx(ell / max(info["path_m"], ell)) if terminated else 0.0)


def test_rf_warmup_takes_the_protocols_first_decisions():
    env = make(rf_warmup=True)
    _obs, info = env.reset(seed=3)
    assert info["decisions"] == env.unwrapped.config.rf_decisions
    assert not info["success"]


def test_score_map_modes():
    env = make(score_map="none")
    obs, _ = env.reset(seed=0)
    assert not obs["score_map"].any()
    env = make(score_map=lambda o: np.full(o.internal.shape, 9, np.uint8))
    obs, _ = env.reset(seed=0)
    inside = obs["internal_map"] != 2  # known cells lie inside the map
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
    env.step(np.array([2.0, 2.0], np.float32))
    second = env.render()
    assert second.shape == first.shape and not np.array_equal(first, second)
    quiet = make()
    quiet.reset(seed=1)
    assert quiet.render() is None
