"""Item 4 of the robustness issue: two writers of one dataset cannot both succeed."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from preempt_base import InvalidInputError, OutputError
from study import load_demonstrations, write_demonstrations

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def test_two_concurrent_study_runs_into_one_out(tmp_path):
    out = tmp_path / "X"
    command = [sys.executable, "-m", "preempt_cli", "study", "--out", str(out), "--drivers", "2",
               "--no-progress"]
    runs = [subprocess.Popen(command, env=ENV, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in runs]
    codes = sorted(code for code, _ in results)
    assert codes[0] == 0 and codes[1] in (1, 2), results
    loser = next(err for code, err in results if code != 0)
    assert "being written by another process" in loser or "exists" in loser
    assert len(load_demonstrations(out).runs) == 16


def test_the_writer_refuses_while_another_process_holds_the_dataset(small_study, tmp_path):
    target = tmp_path / "data"
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import time
        from preempt_base.atomic import output_lock
        with output_lock({str(target)!r}):
            print("locked", flush=True)
            time.sleep(60)
        """)], env=ENV, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(OutputError, match="being written by another process"):
            write_demonstrations(small_study.runs[:2], target)
    finally:
        holder.kill()
        holder.wait()
    assert not target.exists()
    write_demonstrations(small_study.runs[:2], target)
    with pytest.raises(InvalidInputError, match="exists"):
        write_demonstrations(small_study.runs[:3], target)
    assert len(load_demonstrations(target).runs) == 2
