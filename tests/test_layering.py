"""Data flows one way through the package: no module imports from a later stage (README "Layout").

Every ``import`` is read from the source (function-level imports too), so a lazy import cannot
hide an upward dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "alcon"

STAGES: tuple[tuple[str, ...], ...] = (
    ("errors", "_extras", "_io"),
    ("world",),
    ("sim",),
    ("planning",),
    ("semantics",),
    ("learning",),
    ("planners",),
    ("eval",),
    ("viz",),
    ("envs",),
    ("ros",),
    ("cli", "__main__"),
)
"""Stages in data-flow order; a module may import from its own stage and earlier ones."""

RANK = {name: i for i, names in enumerate(STAGES) for name in names}


def _stage(module: str) -> str:
    """``alcon.world.grid`` -> ``world``; ``alcon._io`` -> ``_io``."""
    return module.split(".")[1]


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
    return [(line, m) for line, m in found if m.startswith("alcon.")]


MODULES = sorted(p for p in SRC.rglob("*.py") if p.name != "__init__.py" or p.parent != SRC)


def test_every_package_has_a_stage() -> None:
    packages = {p.relative_to(SRC).parts[0].removesuffix(".py") for p in MODULES}
    assert packages <= set(RANK), f"packages without a stage: {sorted(packages - set(RANK))}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_no_import_from_a_later_stage(path: Path) -> None:
    own = RANK[path.relative_to(SRC).parts[0].removesuffix(".py")]
    upward = [f"line {line}: {m}" for line, m in _imports(path) if RANK[_stage(m)] > own]
    assert not upward, f"{path.relative_to(SRC)} imports from a later stage: {upward}"

