"""Fixtures of the recorder tests: headless SDL, a small window, fake joysticks, scripted events."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import pytest

# Headless: SDL's dummy video and audio drivers need no display or sound card.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

pygame = pytest.importorskip("pygame", reason="the recorder needs the `record` extra (pygame-ce)")


class FakeJoystick:
    """The part of pygame's Joystick the sources use, with settable axes."""

    def __init__(self, n_axes: int = 6, instance_id: int = 7, name: str = "Fake G29") -> None:
        self.axes = [0.0] * n_axes
        self.instance_id = instance_id
        self.name = name
        self.broken = False

    def get_axis(self, axis_number: int) -> float:
        if self.broken:
            raise pygame.error("Joystick not initialized")
        return self.axes[axis_number]

    def get_numaxes(self) -> int:
        return len(self.axes)

    def get_instance_id(self) -> int:
        return self.instance_id

    def get_name(self) -> str:
        return self.name


class ScriptedEvents:
    """An event source for the window: ``events[frame]`` is delivered at that poll (0-based)."""

    def __init__(
        self, events: dict[int, Sequence[object]] | None = None, on_poll: Callable[[int], None] | None = None
    ) -> None:
        self.events = dict(events or {})
        self.on_poll = on_poll
        self.polls = 0

    def __call__(self) -> list:
        frame = self.polls
        self.polls += 1
        if self.on_poll is not None:
            self.on_poll(frame)
        pygame.event.pump()
        return list(self.events.get(frame, ()))


@pytest.fixture
def fake_joystick() -> FakeJoystick:
    """A wheel at rest: centred, pedals released (G29 pedals read +1 released)."""
    joystick = FakeJoystick()
    joystick.axes[2] = joystick.axes[3] = 1.0
    return joystick


@pytest.fixture
def window_factory():
    """Opens small, headless, non-real-time windows and closes them after the test."""
    from study.recorder import SimulatorWindow, ViewSettings, WindowSettings

    opened = []

    def make(events=None, width: int = 320, height: int = 180, **kwargs):
        settings = WindowSettings(ViewSettings(width, height), realtime=False, interactive=False, **kwargs)
        window = SimulatorWindow(settings, events=events)
        opened.append(window)
        return window

    yield make
    for window in opened:
        window.close()
