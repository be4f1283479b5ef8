"""Shared test configuration."""

import importlib.util
import os

import pytest
from hypothesis import settings

# Plots in tests render off-screen (matplotlib reads this when it is first imported).
os.environ.setdefault("MPLBACKEND", "Agg")

settings.register_profile("ci", deadline=None, max_examples=50, derandomize=True)
settings.register_profile("dev", deadline=None, max_examples=50)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

EXTRA_OF_MODULE = {
    "matplotlib": "plot",
    "PIL": "plot",
    "pyarrow": "parquet",
    "distributed": "distributed",
    "rosbags": "ros",
    "piqp": "crosscheck",
    "clarabel": "crosscheck",
    "foxglove": "mcap",
    "mcap": "mcap",
}
"""The optional extra that brings each optional module (see pyproject.toml)."""


def require_extra(*modules: str) -> pytest.MarkDecorator:
    """Skip a test, with the install hint as the reason, when an optional module is missing."""
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    extras = sorted({EXTRA_OF_MODULE.get(m, m) for m in missing})
    return pytest.mark.skipif(
        bool(missing),
        reason=f"needs {', '.join(missing)}: pip install 'preemptive-planner[{','.join(extras)}]'")


@pytest.fixture(scope="session")
def small_study(tmp_path_factory):
    """Three simulated drivers through the protocol, written to disk (the world's and study's tests)."""
    from study import run_study

    path = tmp_path_factory.mktemp("study") / "data"
    return run_study(path, n_drivers=3, seed=5)


@pytest.fixture(autouse=True)
def _peers_only_when_asked(request, monkeypatch, tmp_path_factory):
    """Keep a peers' environment installed on the machine out of tests not marked ``peers``.

    With it installed, ``bench commonroad`` adds CriMe's measures to every row (a subprocess
    per row); the tests of the table as it was, and of everything else, must not depend on
    whether ``preempt peers install`` was run here.
    """
    if request.node.get_closest_marker("peers") is None:
        monkeypatch.setenv("PREEMPT_PEERS_VENV", str(tmp_path_factory.getbasetemp() / "no-peers-venv"))
