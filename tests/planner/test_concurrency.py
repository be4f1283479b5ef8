"""The planner's concurrency contract: one instance from several threads plans as from one
thread, and several instances in several threads each plan on their own (issue 33, row 1).

The cycles run in a subprocess (``tests/planner/hammer.py``) under ``faulthandler``: without
the lock, four threads corrupt OSQP's memory and kill the process, which fails the test here."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("mode", "compared"), [("shared", 80), ("separate", 4 * 80)])
def test_four_threads_plan_exactly_as_one(mode, compared):
    run = subprocess.run([sys.executable, "-X", "faulthandler", "-m", "tests.planner.hammer", mode, "4"],
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, f"the hammered process died ({run.returncode}):\n{run.stderr[-3000:]}"
    outcome = json.loads(run.stdout.strip().splitlines()[-1])
    assert outcome == {"compared": compared, "differ": []}
    assert "ERROR in osqp" not in run.stderr  # OSQP's own complaint about data mixed mid-update

