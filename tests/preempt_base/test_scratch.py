"""Scratch folders: removed after the block, and a killed process's removed by the next run."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

from preempt_base.scratch import process_alive, scratch_directory


def _dead_pid() -> int:
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    return int(done.stdout)


def test_the_folder_goes_and_a_dead_process_folder_goes_with_it(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dead = _dead_pid()
    assert not process_alive(dead) and process_alive(os.getpid())
    stale = tmp_path / f"preempt-test-{dead}-abc"
    (stale / "inner").mkdir(parents=True)
    living = tmp_path / f"preempt-test-{os.getpid()}-def"
    living.mkdir()
    other = tmp_path / f"preempt-other-{dead}-x"
    other.mkdir()
    with scratch_directory("preempt-test-") as folder:
        assert folder.parent == tmp_path and folder.name.startswith(f"preempt-test-{os.getpid()}-")
        (folder / "file").write_text("x")
        assert not stale.exists()
    assert not folder.exists()
    assert living.exists() and other.exists()  # a living process's folder, another prefix's
