"""The pygame window: the real-time loop that drives a run, pauses, prompts and screenshots.

Real time: the plant steps once per control period (0.1 s) from the input source, while the
view renders as fast as ``max_fps`` allows, interpolating the pose between the last two
samples. With ``realtime=False`` every frame is exactly one control period and nothing waits
(scripted sources, tests, screenshots, benchmarks): the loop and the recording are the same.

A run pauses while its device is unplugged (SDL's ``JOYDEVICEREMOVED``) or while the driver
holds it with ``P``; simulated time stands still, so the recording only misses the pause.
When the device is back the run resumes after a short countdown. ``Esc`` or closing the
window aborts the run: nothing of it is written.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from preempt_base import InvalidInputError
from preempt_base.atomic import atomic_save
from preempt_base.validation import require_range
from study.episode import EpisodeRecord
from study.recorder._pygame import require_pygame
from study.recorder.drive import Drive
from study.recorder.inputs import InputSource
from study.recorder.view import FirstPersonView, Hud, ViewSettings

__all__ = ["DriveOutcome", "Screenshot", "SimulatorWindow", "WindowSettings", "save_surface_png"]


@dataclass(frozen=True)
class WindowSettings:
    """How the window runs."""

    view: ViewSettings = field(default_factory=ViewSettings)
    """Size and camera."""
    realtime: bool = True
    """Pace the loop by the wall clock (a person drives); else one control period per frame."""
    max_fps: int = 60
    """Frame-rate cap in real time [1/s]."""
    resume_countdown_s: float = 2.0
    """Countdown before a paused run resumes once its device is back [s]."""
    interactive: bool = True
    """Wait for Enter or a button before each run (a person drives); scripts start at once."""

    def __post_init__(self) -> None:
        if not isinstance(self.view, ViewSettings):
            raise InvalidInputError(f"view must be ViewSettings, got {type(self.view).__name__}")
        if not isinstance(self.max_fps, int) or not 1 <= self.max_fps <= 1000:
            raise InvalidInputError(f"max_fps must be an integer in [1, 1000], got {self.max_fps!r}")
        require_range("resume_countdown_s", self.resume_countdown_s, 0.0, 60.0, low_inclusive=True, unit="s")


@dataclass(frozen=True)
class Screenshot:
    """Save the view to ``path`` once the run reaches ``at_s``, then stop the run unrecorded."""

    path: Path
    """PNG file to write."""
    at_s: float = 0.0
    """Run time of the picture [s]."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))
        if self.path.suffix.lower() != ".png":
            raise InvalidInputError(
                f"screenshots are PNG files; the name must end in .png, got {self.path.name!r}"
            )
        require_range("at_s", self.at_s, 0.0, 3600.0, low_inclusive=True, unit="s")


@dataclass(frozen=True)
class DriveOutcome:
    """How a run in the window ended."""

    status: str
    """``"completed"`` (record it), ``"aborted"`` (Esc or window closed) or ``"screenshot"``."""
    record: EpisodeRecord | None
    """The samples when completed."""
    frames: int
    """Frames rendered."""
    pauses: int
    """How many times the run paused (device unplugged or ``P``)."""
    paused_frames: int
    """Frames spent paused."""

    @property
    def completed(self) -> bool:
        """Whether the run reached its end and can be recorded."""
        return self.status == "completed"


def save_surface_png(surface: object, path: str | os.PathLike) -> Path:
    """Write a pygame surface as PNG atomically (temporary file in the same folder, then rename).

    Parameters
    ----------
    surface
        A pygame surface.
    path
        The PNG file to write.
    """
    pygame = require_pygame()
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InvalidInputError(f"screenshots are PNG files; the name must end in .png, got {path.name!r}")
    # The temporary file keeps the .png suffix, from which pygame picks the format.
    return atomic_save(path, lambda tmp: pygame.image.save(surface, str(tmp)))


class SimulatorWindow:
    """The driving-simulator window.

    Parameters
    ----------
    settings
        Size, camera and pacing.
    events
        Returns the pending SDL events (default ``pygame.event.get``); tests pass synthetic ones.
    title
        Window caption.
    screenshot_path
        Where ``F12`` saves the current view (PNG); ``None`` disables the key.
    frame_clock
        Waits for the next frame at most the given rate [1/s] and returns the milliseconds
        since the previous call (default ``pygame.time.Clock().tick``); tests pass a fake.
    """

    def __init__(
        self,
        settings: WindowSettings | None = None,
        events: Callable[[], Sequence[object]] | None = None,
        title: str = "preempt record",
        screenshot_path: str | os.PathLike | None = None,
        frame_clock: Callable[[int], int] | None = None,
    ) -> None:
        pygame = require_pygame()
        self.settings = settings if settings is not None else WindowSettings()
        self._pygame = pygame
        pygame.display.init()
        pygame.font.init()
        pygame.joystick.init()
        view = self.settings.view
        self.surface = pygame.display.set_mode((view.width_px, view.height_px))
        pygame.display.set_caption(title)
        self._events = events if events is not None else pygame.event.get
        self._frame_clock = frame_clock if frame_clock is not None else pygame.time.Clock().tick
        self.screenshot_path = None if screenshot_path is None else Path(screenshot_path)
        self.frames = 0
        """Frames rendered since the window opened."""

    def close(self) -> None:
        """Close the window (the pygame display)."""
        self._pygame.display.quit()

    def __enter__(self) -> SimulatorWindow:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # Helpers --------------------------------------------------------------------------------
    def poll_events(self) -> Sequence[object]:
        """The SDL events pending now (``F12`` saves the view shown last, if enabled)."""
        events = self._events()
        if self.screenshot_path is not None and self.frames > 0:
            pygame = self._pygame
            for event in events:
                if (
                    getattr(event, "type", None) == pygame.KEYDOWN
                    and getattr(event, "key", None) == pygame.K_F12
                ):
                    self.save_screenshot(self.screenshot_path)
        return events

    def is_quit(self, event: object) -> bool:
        """Whether ``event`` asks to stop (window closed or Esc).

        Parameters
        ----------
        event
            A pygame (SDL) event.
        """
        pygame = self._pygame
        etype = getattr(event, "type", None)
        return etype == pygame.QUIT or (
            etype == pygame.KEYDOWN and getattr(event, "key", None) == pygame.K_ESCAPE
        )

    def is_confirm(self, event: object) -> bool:
        """Whether ``event`` confirms a prompt (Enter or a joystick button).

        Parameters
        ----------
        event
            A pygame (SDL) event.
        """
        pygame = self._pygame
        etype = getattr(event, "type", None)
        return etype == pygame.JOYBUTTONDOWN or (
            etype == pygame.KEYDOWN and getattr(event, "key", None) in (pygame.K_RETURN, pygame.K_KP_ENTER)
        )

    def tick(self) -> float:
        """Wait for the next frame; the frame's duration [s]."""
        if self.settings.realtime:
            return self._frame_clock(self.settings.max_fps) / 1000.0
        return 0.0

    def show(self, view: FirstPersonView, pose: np.ndarray, hud: Hud) -> list:
        """Render one frame and flip it to the screen; returns the draw list.

        Parameters
        ----------
        view
            The first-person view to render.
        pose
            The ego's Cartesian state.
        hud
            Speedometer and messages.
        """
        items = view.render(self.surface, pose, hud)
        self._pygame.display.flip()
        self.frames += 1
        return items

    def save_screenshot(self, path: str | os.PathLike) -> Path:
        """Save what the window shows now as PNG.

        Parameters
        ----------
        path
            The PNG file to write (atomically).
        """
        return save_surface_png(self.surface, path)

    # Prompts --------------------------------------------------------------------------------
    def wait_for_start(
        self,
        view: FirstPersonView,
        pose: np.ndarray,
        source: InputSource,
        message: str,
        lines: Sequence[str] = (),
    ) -> bool:
        """Show the start of the next run until the person confirms; False if they quit.

        Non-interactive windows return at once (after drawing one frame).

        Parameters
        ----------
        view
            The first-person view to render.
        pose
            The ego's Cartesian start state.
        source
            Who drives (a confirmation from it starts the run).
        message
            The headline shown.
        lines
            Further lines shown under it.
        """
        hud = Hud(speed_mps=float(pose[3]), title="", message=message, lines=tuple(lines))
        while True:
            for event in self.poll_events():
                source.handle_event(event)
                if self.is_quit(event):
                    return False
                if self.is_confirm(event):
                    return True
            self.show(view, pose, hud)
            if not self.settings.interactive:
                return True
            self.tick()

    def confirm(self, prompt: str) -> None:
        """Show a prompt on a blank screen until Enter or a joystick button (calibration).

        Parameters
        ----------
        prompt
            The text shown.
        """
        pygame = self._pygame
        view = self.settings.view
        font = pygame.font.Font(None, max(int(34 * view.height_px / 720), 12))
        while True:
            for event in self.poll_events():
                if self.is_quit(event):
                    raise InvalidInputError("calibration aborted (Esc or window closed)")
                if self.is_confirm(event):
                    return
            self.surface.fill((20, 24, 30))
            image = font.render(prompt, True, (240, 240, 240))
            self.surface.blit(image, image.get_rect(center=(view.width_px // 2, view.height_px // 2)))
            pygame.display.flip()
            self.tick()

    # The run --------------------------------------------------------------------------------
    def drive(
        self,
        drive: Drive,
        source: InputSource,
        view: FirstPersonView,
        title: str = "",
        screenshot: Screenshot | None = None,
    ) -> DriveOutcome:
        """Drive ``drive`` to its end in real time with ``source`` at the wheel.

        Parameters
        ----------
        drive
            The run to drive.
        source
            Who drives.
        view
            The first-person view to render.
        title
            Shown in the window's title bar.
        screenshot
            Save the view at a position and stop the run unrecorded; None to drive to the end.
        """
        pygame = self._pygame
        dt = drive.dt_s
        realtime = self.settings.realtime
        accumulated = 0.0
        user_paused = False
        was_paused = False
        countdown = 0.0
        pauses = paused_frames = frames = 0
        if realtime:
            # Forget the time spent before the run (prompt, writing the last run) so the car
            # does not start with a burst of catch-up steps.
            self._frame_clock(0)
        while True:
            frame_dt = self.tick() if realtime else dt
            for event in self.poll_events():
                source.handle_event(event)
                if self.is_quit(event):
                    return DriveOutcome("aborted", None, frames, pauses, paused_frames)
                if (
                    getattr(event, "type", None) == pygame.KEYDOWN
                    and getattr(event, "key", None) == pygame.K_p
                ):
                    user_paused = not user_paused
            source.update(frame_dt)
            paused = user_paused or not source.connected
            message: str = ""
            lines: tuple[str, ...] = ()
            if paused:
                if not was_paused:
                    pauses += 1
                countdown = self.settings.resume_countdown_s
                paused_frames += 1
                accumulated = 0.0
                if not source.connected:
                    message = "Controller disconnected"
                    lines = ("Plug it back in to continue; the run waits.", "Esc ends the session.")
                else:
                    message, lines = "Paused", ("Press P to continue.",)
            elif countdown > 1e-9:  # (a tolerance: the countdown falls in frame-time steps)
                # Back from a pause: give the driver a moment before the car moves again.
                countdown -= frame_dt
                paused_frames += 1
                message = f"Continuing in {math.ceil(countdown - 1e-9)} s" if countdown > 1e-9 else ""
            else:
                accumulated = accumulated + frame_dt if realtime else dt
                # After a long stall (window dragged, machine busy) do not race to catch up.
                accumulated = min(accumulated, 5.0 * dt)
                while accumulated >= dt - 1e-9 and not drive.finished:
                    drive.step(source.read(drive.context()))
                    accumulated -= dt
            was_paused = paused
            inp = drive.last_input
            hud = Hud(float(drive.state[3]), inp.steer, inp.throttle, inp.brake, title, message, tuple(lines))
            alpha = accumulated / dt if realtime and not drive.finished else 1.0
            self.show(view, drive.pose(alpha), hud)
            frames += 1
            if screenshot is not None and drive.t_s >= screenshot.at_s - 1e-9:
                self.save_screenshot(screenshot.path)
                return DriveOutcome("screenshot", None, frames, pauses, paused_frames)
            if drive.finished:
                return DriveOutcome("completed", drive.record(), frames, pauses, paused_frames)
