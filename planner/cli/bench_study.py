"""`preempt bench` targets for the study benchmark (none available yet)."""

from __future__ import annotations

import argparse


def register(targets: argparse._SubParsersAction) -> None:
    """Add this module's benchmark targets (none yet)."""
