"""``alcon --help`` and every subcommand's ``--help`` work, and every option explains itself."""

from __future__ import annotations

import argparse

import pytest

from alcon.cli import build_parser, main


def _commands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    """``(path, parser)`` for the parser and every (nested) subcommand."""
    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, prefix + (name,))


COMMANDS = list(_commands(build_parser()))
EXPECTED = {(), ("benchmark",), ("calibrate",), ("train",), ("render",), ("maps",), ("maps", "show"), ("maps", "convert"),
            ("maps", "prior"), ("ros",), ("ros-sim",)}


def test_every_expected_command_exists():
    assert EXPECTED <= {path for path, _ in COMMANDS}


@pytest.mark.parametrize("path", [p for p, _ in COMMANDS], ids=lambda p: " ".join(p) or "alcon")
def test_help_exits_0(path, capsys):
    with pytest.raises(SystemExit) as info:
        main([*path, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: alcon") and len(out.splitlines()) > 3


@pytest.mark.parametrize("path, parser", COMMANDS, ids=[" ".join(p) or "alcon" for p, _ in COMMANDS])
def test_every_option_and_subcommand_has_help(path, parser):
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                if not (choice.help or "").strip():
                    missing.append(f"subcommand {choice.dest}")
            continue
        if action.help == argparse.SUPPRESS:
            continue
        if not (action.help or "").strip():
            missing.append("/".join(action.option_strings) or action.dest)
    assert not missing, f"alcon {' '.join(path)}: no help for {', '.join(missing)}"


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.startswith("alcon ")
