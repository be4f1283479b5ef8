"""A reader that closes the pipe early (`preempt ... | head`) ends the command quietly."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from preempt_cli.exit_codes import EXIT_BROKEN_PIPE, EXIT_OK


def _run_into_closed_pipe(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess[bytes]:
    """Run ``preempt ARGS`` with its standard output a pipe whose read end is already closed."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # closed before the child starts: its first write to stdout fails
    try:
        return subprocess.run([sys.executable, "-m", "preempt_cli", *args], stdout=write_end,
                              stderr=subprocess.PIPE, env=env, timeout=120, check=False)
    finally:
        os.close(write_end)


@pytest.mark.parametrize("args", [["cache", "info"], ["cache", "info", "--json"]], ids=["text", "json"])
def test_closed_pipe_is_exit_141_without_a_message(args: list[str], tmp_path: Path) -> None:
    env = dict(os.environ, PREEMPT_CACHE_DIR=str(tmp_path / "cache"))
    done = _run_into_closed_pipe(args, env)
    assert done.returncode == EXIT_BROKEN_PIPE, done.stderr.decode()
    assert done.stderr == b""


def test_an_open_pipe_is_read_to_the_end(tmp_path: Path) -> None:
    env = dict(os.environ, PREEMPT_CACHE_DIR=str(tmp_path / "cache"))
    done = subprocess.run([sys.executable, "-m", "preempt_cli", "cache", "info"], capture_output=True,
                          env=env, timeout=120, check=False)
    assert done.returncode == EXIT_OK, done.stderr.decode()
    assert done.stdout.decode().startswith(f"folder:    {tmp_path / 'cache'}")
