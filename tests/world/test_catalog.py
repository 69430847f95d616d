"""Workspace names: generated homes and office floors beside map files."""

from __future__ import annotations

from pathlib import Path

import pytest

from alcon.errors import AlconError
from alcon.world.building import generate_building
from alcon.world.catalog import is_generated, open_workspace, procedural_building_names, procedural_names, workspace_names


def test_names_of_generated_workspaces() -> None:
    assert procedural_names(2, 3) == ["procedural:3", "procedural:4"]
    assert procedural_building_names(2, 5) == ["procedural-building:5", "procedural-building:6"]
    assert is_generated("procedural-building:5") and is_generated("procedural:5")
    assert not is_generated("maps/procedural-building.yaml") and not is_generated("procedural.yaml")


def test_open_a_building_by_name() -> None:
    ws = open_workspace("procedural-building:5")
    assert ws.name == "procedural-building:5" and ws.objects == generate_building(5).objects
    assert open_workspace("procedural-building:5", None).objects == ws.objects  # no furnish seed applies
    for bad in ("procedural-building:x", "procedural-building:-1", "procedural-building:", "procedural:1.5"):
        with pytest.raises(AlconError, match="bad procedural workspace name"):
            open_workspace(bad)


def test_workspace_names_keep_generated_names_and_expand_files(tmp_path: Path) -> None:
    (tmp_path / "a.yaml").write_text("image: a.pgm\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.yaml").write_text("image: b.pgm\n")
    got = workspace_names(["procedural-building:1", str(tmp_path / "a.yaml"), "procedural:2", str(tmp_path),
                           "procedural-building:1"])
    assert got == ["procedural-building:1", str(tmp_path / "a.yaml"), "procedural:2", str(tmp_path / "sub" / "b.yaml")]
    with pytest.raises(AlconError, match="no such file"):
        workspace_names(["procedural-building:1", str(tmp_path / "missing.yaml")])
