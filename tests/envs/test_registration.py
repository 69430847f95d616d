"""``import alcon`` registers the Gymnasium ids cheaply, and works without gymnasium."""

from __future__ import annotations

import subprocess
import sys

import pytest


def run(code: str) -> list[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.splitlines()


def test_import_alcon_registers_every_id_without_importing_the_env():
    pytest.importorskip("gymnasium")
    out = run(
        "import sys, alcon, gymnasium as gym\n"
        "print(sorted(gym.registry[i].entry_point for i in alcon.envs.ENV_IDS))\n"
        "print([m for m in ('alcon.envs.ldalc', 'alcon.sim', 'alcon.eval', 'torch') if m in sys.modules])\n"
        "env = gym.make('alcon/LDALC-v0', workspaces=['procedural:0'], score_map='none', window_cells=16)\n"
        "print(type(env.unwrapped).__name__)\n"
    )
    assert out == [str(["alcon.envs.ldalc:LdAlcEnv"] * 3), "[]", "LdAlcEnv"]


def test_without_gymnasium_import_alcon_works_and_the_env_names_its_extra():
    out = run(
        "import sys\n"
        "sys.modules['gymnasium'] = None  # as if not installed\n"
        "import alcon\n"
        "print(alcon.envs.register_envs())\n"
        "try:\n"
        "    import alcon.envs.ldalc\n"
        "except ImportError as err:\n"
        "    print(type(err).__name__, 'alcon[gym]' in str(err))\n"
    )
    assert out == ["False", "MissingExtra True"]
