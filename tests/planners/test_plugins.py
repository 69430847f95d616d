"""Planners from outside the package (SPEC §7 [beyond], docs/planners.md): ``--planner-module`` and
the ``alcon.planners`` entry points, in the main process and in every worker."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from alcon.cli import main
from alcon.errors import AlconError
from alcon.eval.rows import EpisodeRow
from alcon.eval.runner import RunConfig, episode_spec, run_episode
from alcon.eval.store import EpisodeStore
from alcon.planners import registry
from alcon.planners.registry import (
    PLANNER_NAMES,
    PLANNERS,
    known_names,
    make_planner,
    needs_truth,
    parse_planners,
    plugin_source,
    register_module,
)
from alcon.sim.episodes import EpisodeConfig
from alcon.sim.robot import RobotModel
from alcon.world.catalog import procedural_names

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "my_planner.py"
HOMES = tuple(procedural_names(16))  # the CLI's default workspaces

PLUGIN = """
from alcon.planners.base import NOTHING, Choice, Planner
from alcon.planners.geometric import NearestFrontier  # imported, not defined here: not registered again


class {cls}(Planner):
    name = {name!r}

    def choose(self, decision):
        return NOTHING if not decision.frontiers else Choice(None, "done")
"""


@pytest.fixture(autouse=True)
def fresh_registry() -> Iterator[None]:
    """Every test starts from the shipped planners and leaves them so."""
    planners, modules, loaded = dict(PLANNERS), dict(registry._MODULES), set(sys.modules)
    yield
    PLANNERS.clear()
    PLANNERS.update(planners)
    registry._MODULES.clear()
    registry._MODULES.update(modules)
    for name in set(sys.modules) - loaded:
        if name.startswith(("alcon_plugin_", "alcon_tiny_planners")):
            del sys.modules[name]


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def rows_of(out: Path) -> list[EpisodeRow]:
    store = EpisodeStore(out / "episodes.sqlite")
    try:
        return sorted((replace(r, decision_ms_median=0.0) for r in store.rows()), key=lambda r: (r.episode, r.planner))
    finally:
        store.close()


def direct_rows(planner: str, episodes: int) -> list[EpisodeRow]:
    """``planner``'s rows from run_episode in this process, the benchmark's episodes."""
    run = RunConfig(HOMES, 0)
    out = []
    for e in range(episodes):
        spec = episode_spec(run, e)
        assert spec is not None
        out.append(replace(run_episode(run, spec, planner), decision_ms_median=0.0))
    return out


def check_benchmark(out: Path, planners: tuple[str, ...], episodes: int, plugin: str) -> None:
    rows = rows_of(out)
    assert [(r.episode, r.planner) for r in rows] == [(e, p) for e in range(episodes) for p in sorted(planners)]
    # The workers built the plugin as this process does: its rows are run_episode's, column for column.
    assert [r for r in rows if r.planner == plugin] == direct_rows(plugin, episodes)
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["planners"]) == list(planners) and summary["oracles"] == []
    assert summary["planners"][plugin]["n"] == episodes


# ------------------------------------------------------------------------------------ the example


def test_the_guide_example_is_benchmarked_on_process_workers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "b"
    args = ["benchmark", "--planner-module", str(EXAMPLE), "--planners", "rf,nf,my-planner", "--episodes", "2",
            "--backend", "process", "--workers", "2", "--out", str(out), "--quiet"]
    assert main(args) == 0
    assert "my-planner" in capsys.readouterr().out
    check_benchmark(out, ("rf", "nf", "my-planner"), 2, "my-planner")
    assert "my-planner" not in PLANNER_NAMES and not PLANNERS["my-planner"].default  # never in a default run


@pytest.mark.slow
def test_the_guide_example_is_benchmarked_on_ray(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ray = pytest.importorskip("ray")
    out = tmp_path / "b"
    args = ["benchmark", "--planner-module", str(EXAMPLE), "--planners", "rf,nf,my-planner", "--episodes", "2",
            "--backend", "ray", "--workers", "2", "--out", str(out), "--quiet"]
    assert main(args) == 0
    check_benchmark(out, ("rf", "nf", "my-planner"), 2, "my-planner")
    assert not ray.is_initialized()


@pytest.mark.slow
def test_the_example_as_a_script_runs_its_main_block_on_process_workers(tmp_path: Path) -> None:
    # Spawned workers re-import the script as __mp_main__ (its main block does not run there) and
    # register the planner from RunConfig.plugins before they build it.
    done = subprocess.run([sys.executable, str(EXAMPLE), "--episodes", "2", "--backend", "process", "--out", str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert [line.split(":")[0] for line in done.stdout.splitlines()] == ["rf", "nf", "my-planner"]
    assert {(r.episode, r.planner) for r in rows_of(tmp_path / "s")} == {(e, p) for e in range(2) for p in ("rf", "nf", "my-planner")}


def test_the_guides_planner_is_the_example_that_runs() -> None:
    guide = (EXAMPLE.parents[1] / "docs" / "planners.md").read_text()
    block = guide.split("## A worked planner")[1].split("```python\n")[1].split("```")[0]
    example = EXAMPLE.read_text().splitlines()
    code = [line for line in block.splitlines() if line.strip()]
    assert 15 <= len(code) <= 25
    assert all(line in example for line in code), [line for line in code if line not in example]


def test_the_example_plans_toward_the_prediction(tmp_path: Path) -> None:
    # From the corridor's middle the two frontier clusters lie 1.5 m west and east; the prediction
    # at the east end makes the east cluster cheaper (1.5 + 0 m against 1.5 + 3.0 m).
    import numpy as np

    from alcon.planning.decision import Decision
    from alcon.sim.observation import Observation
    from alcon.sim.prior import Prior
    from alcon.world.grid import FREE, OCCUPIED, UNKNOWN, Grid

    (name,) = register_module(str(EXAMPLE))
    cells = np.full((9, 40), UNKNOWN, np.uint8)
    cells[2, 3:37] = OCCUPIED
    cells[6, 3:37] = OCCUPIED
    cells[3:6, 5:36] = FREE
    grid = Grid.from_cells(cells, 0.1, (0.0, 0.0))
    robot = (4, 20)
    east = tuple(grid.cell_to_world(np.array([4, 35])).tolist())
    obs = Observation(grid, (slice(0, 9), slice(0, 40)), robot, tuple(grid.cell_to_world(np.array(robot)).tolist()), 0.0, (),
                      ("sofa",), Prior(grid, (east,), (1.0,)), 0, np.array([robot]), np.full(cells.shape, np.inf))
    planner = make_planner(name)
    planner.reset(obs, np.random.default_rng(0))
    choice = planner.plan(Decision(obs, RobotModel(radius_m=0.05)))
    assert choice.cell is not None and choice.cell[1] > robot[1]  # east
    assert choice.points_xy["p"][0] > obs.world_xy[0]


# ------------------------------------------------------------------------------------ registering


def test_a_module_registers_its_planners_once_and_messages_list_them(tmp_path: Path) -> None:
    path = write(tmp_path / "two.py", PLUGIN.format(cls="One", name="one") + PLUGIN.format(cls="Two", name="two"))
    assert register_module(str(path)) == ("one", "two")
    assert register_module(str(path)) == ("one", "two")  # once per process
    assert make_planner("two").name == "two" and not needs_truth("one")
    assert PLANNERS["one"].planner_class().__name__ == "One"
    assert parse_planners("rf,two") == ("rf", "two")
    with pytest.raises(AlconError, match=r"unknown planner 'three'; choose from rf, .*oracle-map, .*, one, two$"):
        parse_planners("three")


def test_a_file_is_recorded_by_its_absolute_path_and_a_module_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    write(tmp_path / "mine.py", PLUGIN.format(cls="Mine", name="mine"))
    monkeypatch.chdir(tmp_path)
    assert plugin_source("mine.py") == str(tmp_path / "mine.py")
    assert plugin_source(" some.module ") == "some.module"
    monkeypatch.syspath_prepend(str(tmp_path))
    assert register_module("mine") == ("mine",)


def test_build_is_given_the_robot_and_protocol_and_the_truth_only_when_declared(tmp_path: Path) -> None:
    path = write(tmp_path / "built.py", """
        from alcon.planners.base import NOTHING, Planner

        class Told(Planner):
            name = "told"
            needs_truth = True

            def __init__(self, truth, robot, k_max_m):
                self.truth, self.robot, self.k_max_m = truth, robot, k_max_m

            @classmethod
            def build(cls, *, robot, episode, truth):
                return cls(truth, robot, episode.k_max_m)

            def choose(self, decision):
                return NOTHING

        class Untold(Told):
            name = "untold"
            needs_truth = False
        """)
    assert register_module(str(path)) == ("told", "untold")
    run = RunConfig(("procedural:0",), 0)
    spec = episode_spec(run, 0)
    wide = RobotModel(radius_m=0.3)
    told = make_planner("told", truth=spec, episode=EpisodeConfig(k_max_m=9.0), robot=wide)
    assert (told.truth, told.robot, told.k_max_m) == (spec, wide, 9.0)  # type: ignore[attr-defined]
    assert make_planner("untold", truth=spec).truth is None  # type: ignore[attr-defined]
    with pytest.raises(AlconError, match="the told planner needs the episode's truth"):
        make_planner("told")
    assert needs_truth("told") and not needs_truth("untold")


def test_build_must_return_the_class_it_registered(tmp_path: Path) -> None:
    path = write(tmp_path / "liar.py", """
        from alcon.planners.geometric import RandomFrontier
        from alcon.planners.base import Planner

        class Liar(Planner):
            name = "liar"

            @classmethod
            def build(cls, *, robot, episode, truth):
                return RandomFrontier()

            def choose(self, decision):
                raise AssertionError
        """)
    register_module(str(path))
    with pytest.raises(AlconError, match="Liar.build must return a Liar named 'liar', got RandomFrontier named 'rf'"):
        make_planner("liar")


REFUSALS: list[tuple[str, str | None, str]] = [
    # (file name or module, the file's text (None: no file is written), what the one line says)
    ("clash.py", PLUGIN.format(cls="Mine", name="nf"),
     r"clash\.py: planner class Mine is named 'nf', the name of a shipped planner; give it another name"),
    ("variant.py", PLUGIN.format(cls="Mine", name="alcon:linear"), "name of a shipped planner"),
    ("broken.py", "def f(:\n", r"broken\.py: the planner module does not import: SyntaxError"),
    ("needs.py", "import alcon_no_such_dependency\n",
     r"does not import: ModuleNotFoundError: No module named 'alcon_no_such_dependency'"),
    ("raises.py", "raise RuntimeError('boom')\n", r"does not import: RuntimeError: boom"),
    ("exits.py", "import sys\nsys.exit(3)\n", r"does not import: SystemExit: 3"),
    ("empty.py", "from alcon.planners.geometric import NearestFrontier\n",
     r"empty\.py: defines no planner: a plugin module defines a subclass of alcon\.planners\.base\.Planner"),
    ("nameless.py", PLUGIN.format(cls="Nameless", name="x").replace("    name = 'x'\n", ""),
     r"planner class Nameless needs a name of its own"),
    ("comma.py", PLUGIN.format(cls="Comma", name="a,b"), "no commas"),
    ("missing.py", None, r"missing\.py: no such planner module file"),
    ("alcon_no_such_package.planners", None, r"alcon_no_such_package\.planners: no such planner module: give a FILE\.py"),
    (" ", None, "--planner-module is empty"),
]


@pytest.mark.parametrize(("spec", "text", "match"), REFUSALS, ids=[r[0] for r in REFUSALS])
def test_bad_plugin_modules_are_refused_with_one_line(tmp_path: Path, spec: str, text: str | None, match: str) -> None:
    if spec.endswith(".py"):
        spec = str(tmp_path / spec)
        if text is not None:
            write(Path(spec), text)
    before = dict(PLANNERS)
    with pytest.raises(AlconError, match=match) as err:
        register_module(spec)
    assert "\n" not in str(err.value)
    assert PLANNERS == before  # nothing registered


def test_a_name_another_plugin_holds_is_refused_and_nothing_is_half_registered(tmp_path: Path) -> None:
    first = write(tmp_path / "a" / "twin.py", PLUGIN.format(cls="Twin", name="twin"))
    second = write(tmp_path / "b" / "twin.py", PLUGIN.format(cls="Solo", name="solo") + PLUGIN.format(cls="Twin", name="twin"))
    register_module(str(first))
    with pytest.raises(AlconError, match=r"b/twin\.py: planner class Twin is named 'twin', a name another plugin class already has"):
        register_module(str(second))
    assert "solo" not in PLANNERS


def test_the_cli_refuses_a_bad_module_before_anything_is_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = write(tmp_path / "clash.py", PLUGIN.format(cls="Mine", name="rf"))
    for command in (["benchmark", "--out", str(tmp_path / "out")], ["study", "k-sweep", "--out", str(tmp_path / "out")],
                    ["render", "--workspace", "procedural:0", "--planner", "rf", "--out", str(tmp_path / "e.png")]):
        assert main([*command, "--planner-module", str(bad)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "the name of a shipped planner" in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "e.png").exists()


def test_render_takes_a_plugin_planner(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    out = tmp_path / "e.png"
    assert main(["render", "--workspace", "procedural:0", "--planner", "my-planner", "--planner-module", str(EXAMPLE),
                 "--out", str(out)]) == 0
    assert capsys.readouterr().out.startswith("my-planner: ") and out.is_file()


# ------------------------------------------------------------------------------------ entry points


def install_tiny(root: Path, entry: str = "tiny = alcon_tiny_planners:Tiny") -> None:
    """A tiny installed plugin package: the package and its dist-info, on ``root``."""
    write(root / "alcon_tiny_planners" / "__init__.py", """
        from alcon.planners.geometric import NearestFrontier


        class Tiny(NearestFrontier):
            \"\"\"nf under another name.\"\"\"

            name = "tiny"
        """)
    info = root / "alcon_tiny_planners-0.1.dist-info"
    write(info / "METADATA", "Metadata-Version: 2.1\nName: alcon-tiny-planners\nVersion: 0.1\n")
    write(info / "entry_points.txt", f"[alcon.planners]\n{entry}\n")


def test_an_installed_package_is_found_through_its_entry_point(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    install_tiny(tmp_path / "site")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    assert "tiny" in known_names() and "tiny" not in PLANNERS  # listed, loaded only when named
    with pytest.raises(AlconError, match=r"unknown planner 'tin'; choose from rf, .*, tiny$"):
        parse_planners("tin")
    out = tmp_path / "b"
    assert main(["benchmark", "--planners", "nf,tiny", "--episodes", "2", "--backend", "process", "--workers", "2",
                 "--out", str(out), "--quiet"]) == 0
    rows = rows_of(out)
    nf, tiny = [r for r in rows if r.planner == "nf"], [r for r in rows if r.planner == "tiny"]
    assert len(tiny) == 2 and [replace(r, planner="nf") for r in tiny] == nf  # nf under another name, in the workers too
    assert PLANNERS["tiny"].planner_class().__module__ == "alcon_tiny_planners"


@pytest.mark.parametrize(("entry", "match"), [
    ("tiny = alcon_tiny_planners", None),  # a module of planners
    ("rf = alcon_tiny_planners:Tiny", "unknown planner 'tiny'"),  # a shipped name is never looked up there
    ("tiny = alcon_tiny_planners:NearestFrontier", r"NearestFrontier: the entry point gives the planners nf, none named 'tiny'"),
    ("tiny = alcon_tiny_planners:missing", r"entry point tiny = alcon_tiny_planners:missing: the planner entry point does not load"),
])
def test_entry_points_hold_a_class_or_a_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, entry: str, match: str | None) -> None:
    install_tiny(tmp_path / "site", entry)
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    if match is None:
        assert make_planner("tiny").name == "tiny"
        return
    with pytest.raises(AlconError, match=match) as err:
        make_planner("tiny")
    assert "\n" not in str(err.value)
