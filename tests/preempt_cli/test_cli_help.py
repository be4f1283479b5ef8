"""Every subcommand of ``preempt`` answers ``--help``."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from preempt_cli import build_parser, main


def _subcommands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*prefix, name)
                yield from _subcommands(sub, (*prefix, name))


COMMANDS = sorted(set(_subcommands(build_parser())))


def test_the_documented_subcommands_exist():
    top = {c[0] for c in COMMANDS}
    assert {"demo", "study", "analyze", "train", "envelope", "drive", "bench"} <= top


@pytest.mark.parametrize("command", COMMANDS, ids=" ".join)
def test_help_exits_cleanly(command, capsys):
    assert main([*command, "--help"]) == 0
    text = capsys.readouterr().out
    assert "usage: preempt" in text
    assert "--quiet" in text or command in (("bench",), ("cache",), ("peers",))  # groups of subcommands


def test_console_script_runs_as_module():
    result = subprocess.run([sys.executable, "-m", "preempt_cli", "--help"], capture_output=True,
                            text=True, check=False)
    assert result.returncode == 0, result.stderr
    assert "demo" in result.stdout
