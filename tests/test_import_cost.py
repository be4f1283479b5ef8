"""`import planner` loads only what planning needs (a subprocess, so the suite's imports do not count)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOT_FOR_PLANNING = ("scipy.stats", "control", "matplotlib", "commonroad", "commonroad_dc", "study",
                    "scenarios.commonroad_io", "pygame")
"""Packages and modules that ``import planner`` must not load: the study, its statistics and
report, the recorder, the CommonRoad tools, python-control (and matplotlib with it)."""


def _loaded(statement: str) -> list[str]:
    """The modules loaded by ``statement`` in a fresh interpreter."""
    code = f"{statement}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.parametrize("statement", ["import planner", "from planner import Planner, default_generators"])
def test_import_planner_loads_neither_the_study_nor_the_statistics(statement: str) -> None:
    loaded = _loaded(statement)
    unwanted = [m for m in loaded if any(m == n or m.startswith(f"{n}.") for n in NOT_FOR_PLANNING)]
    assert unwanted == []
    assert "scenarios.road" in loaded  # the check itself sees the package's modules


def test_the_closed_loops_policies_load_the_drivers_without_the_analysis() -> None:
    """``preempt drive`` and every benchmark import the policies, the human one among them."""
    loaded = _loaded("import benchmarks.policies, study")
    assert "study.driver" in loaded
    assert not {"study.analysis", "study.report", "scipy.stats"} & set(loaded)


def test_the_study_loads_what_it_needs_when_it_is_imported() -> None:
    loaded = _loaded("from study import run_study, analyze_demonstrations, DriverParams")
    assert {"study.runner", "study.analysis", "study.driver"} <= set(loaded)
    assert "scipy.stats" in loaded


def test_the_world_holds_none_of_the_studys_names() -> None:
    import scenarios

    with pytest.raises(AttributeError, match="module 'scenarios' has no attribute 'run_study'"):
        scenarios.run_study  # type: ignore[attr-defined]  # noqa: B018
