"""Every code block of the README runs (or, for shell commands, parses) as written."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from preempt_cli import build_parser
from tests.test_readme_example import README, _embedding_example

DOCS = [README, *sorted((README.parent / "docs").glob("*.md"))]


def blocks(path: Path, language: str) -> list[str]:
    """The fenced blocks of ``language`` in the Markdown file ``path``."""
    return re.findall(rf"^```{language}\n(.*?)^```", path.read_text(encoding="utf-8"), flags=re.S | re.M)


PYTHON = [code for code in blocks(README, "python") if code != _embedding_example()]


def test_the_readme_has_its_blocks():
    # The embedding example runs in test_readme_example.py with its own checks; the others here.
    assert _embedding_example() in blocks(README, "python")
    assert PYTHON and blocks(README, "toml")


@pytest.mark.parametrize("code", PYTHON, ids=lambda code: code.splitlines()[-1][:40])
def test_python_blocks_run_as_written(code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a block that writes a file writes it here
    exec(compile(code, str(README), "exec"), {"__name__": "__readme__"})


@pytest.mark.parametrize("document", blocks(README, "toml"))
def test_toml_blocks_are_valid_scenario_files(document, tmp_path):
    from scenarios import load_scenario

    path = tmp_path / "street.toml"
    path.write_text(document, encoding="utf-8")
    spec = load_scenario(path)
    assert spec.name


def preempt_commands(path: Path) -> list[str]:
    """Every ``preempt ...`` command of the shell blocks (after ``&&``, without comments), with the
    optional parts a synopsis writes in brackets (``[--seed 0]``) taken as given."""
    commands = []
    for block in blocks(path, "bash"):
        for line in block.replace("\\\n", " ").splitlines():
            for part in line.split("&&"):
                words = shlex.split(part.replace("[", " ").replace("]", " "), comments=True)
                while words and "=" in words[0] and not words[0].startswith("-"):
                    words = words[1:]  # an environment assignment before the command (SDL_VIDEODRIVER=dummy)
                if words and words[0] == "preempt":
                    commands.append(shlex.join(words[1:]))
    return commands


COMMANDS = [(path.name, command) for path in DOCS for command in preempt_commands(path)]


def test_the_readme_names_commands():
    assert sum(name == "README.md" for name, _ in COMMANDS) >= 10


@pytest.mark.parametrize(("document", "command"), COMMANDS)
def test_every_preempt_command_of_the_docs_parses(document, command, capsys):
    """Every subcommand and flag named exists, with a value of the right type."""
    try:
        args = build_parser().parse_args(shlex.split(command))
    except SystemExit as stop:
        pytest.fail(f"{document}: `preempt {command}` does not parse: {capsys.readouterr().err.strip()} "
                    f"(exit {stop.code})")
    assert args.handler is not None


def test_the_demo_writes_where_the_readme_says_and_git_ignores_it():
    default = build_parser().parse_args(["demo"]).out
    assert f"`./{default}/`" in README.read_text(encoding="utf-8")
    ignored = (README.parent / ".gitignore").read_text(encoding="utf-8").splitlines()
    assert f"/{default}/" in ignored
