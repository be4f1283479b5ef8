"""Shared fixtures: one small simulated study, written once per test session."""

from __future__ import annotations

import pytest

from scenarios import run_study


@pytest.fixture(scope="session")
def small_study(tmp_path_factory):
    """Three simulated drivers through the protocol, written to disk."""
    path = tmp_path_factory.mktemp("study") / "data"
    return run_study(path, n_drivers=3, seed=5)
