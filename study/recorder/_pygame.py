"""Lazy import of pygame-ce (the optional ``record`` extra) with an install hint."""

from __future__ import annotations

import os
from types import ModuleType

from preempt_base import PlannerError

__all__ = ["MissingExtraError", "require_pygame"]


class MissingExtraError(PlannerError, ImportError):
    """An optional dependency of the recorder is not installed."""


def require_pygame() -> ModuleType:
    """The ``pygame`` module (pygame-ce), imported on first use.

    Raises
    ------
    MissingExtraError
        When pygame-ce is not installed; the message says how to install it.
    """
    # pygame prints a banner on import; the CLI's output is for the user's data, not for it.
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError:
        raise MissingExtraError(
            "the driving-simulator window needs pygame-ce; install it with "
            "`pip install 'preemptive-planner[record]'` (or `pip install pygame-ce`)"
        ) from None
    return pygame
