"""Shared fixtures: the synthetic demonstrations of the constraint tests."""

from tests.constraints.conftest import study_runs, trained

__all__ = ["study_runs", "trained"]
