"""Frame rate of the simulator window (``preempt bench record-fps``).

The window's own real-time loop (:meth:`SimulatorWindow.drive`) runs uncapped with a simulated
driver at the wheel, so every frame includes what a person's frame includes: reading the
input, the plant's control steps when due (10 Hz), the visibility model, building the draw
list, painting and flipping. Frame times come from the loop's own event polls (one per frame).
The draw-list build and the painting are then timed separately on the same run's poses.
Needs the ``record`` extra; runs headless under ``SDL_VIDEODRIVER=dummy``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from scenarios.spec import study_scenario
from study.recorder import (
    Drive,
    DriveSettings,
    FirstPersonView,
    Hud,
    SimulatedDriverSource,
    SimulatorWindow,
    ViewSettings,
    WindowSettings,
    require_pygame,
)
from study.recorder.crowd import CrowdSettings

__all__ = ["RecordFpsTiming", "format_record_fps", "time_record_fps"]


@dataclass(frozen=True)
class RecordFpsTiming:
    """Frame rate of the window's real-time loop."""

    width_px: int
    """Window width [px]."""
    height_px: int
    """Window height [px]."""
    scenario: str
    """Scenario driven."""
    video_driver: str
    """SDL video driver used (``dummy`` when headless)."""
    frames: int
    """Frames rendered by the loop."""
    seconds: float
    """Wall-clock time of the loop [s]."""
    fps: float
    """Frames per second of the loop (frames / seconds)."""
    frame_ms_p50: float
    """Median frame time [ms]."""
    frame_ms_p95: float
    """95th percentile of the frame time [ms]."""
    frame_ms_max: float
    """Longest frame [ms]."""
    draw_list_ms: float
    """Median time to build the draw list (projection, visibility) [ms]."""
    paint_ms: float
    """Median time to paint the draw list, the instruments and flip [ms]."""


def time_record_fps(
    width_px: int = 1280, height_px: int = 720, scenario: str = "van-near-bi", max_seconds: float = 8.0
) -> RecordFpsTiming:
    """Run the window's loop uncapped for one run of ``scenario`` (at most ``max_seconds``).

    Parameters
    ----------
    width_px
        Window width [px].
    height_px
        Window height [px].
    scenario
        A study scenario's name.
    max_seconds
        Longest wall-clock time of the run [s].
    """
    pygame = require_pygame()
    stamps: list[float] = []
    quit_event = pygame.event.Event(pygame.QUIT)

    def events() -> list:
        stamps.append(time.perf_counter())
        pending = pygame.event.get()
        if stamps[-1] - stamps[0] > max_seconds:
            pending.append(quit_event)
        return pending

    settings = WindowSettings(
        ViewSettings(width_px, height_px), realtime=True, max_fps=1000, interactive=False
    )
    spec = study_scenario(scenario, 1.0)
    with SimulatorWindow(settings, events=events) as window:
        drive = Drive(spec, 0, DriveSettings(), CrowdSettings(), crowd_seed=0)
        view = FirstPersonView(drive.world, settings.view, drive.crowd)
        source = SimulatedDriverSource(seed=0)
        source.start_run(spec, drive.settings.vehicle)
        outcome = window.drive(drive, source, view, "benchmark")
        record = drive.record()
        poses = list(record.states)
        driver = pygame.display.get_driver()
        frame_ms = np.diff(np.asarray(stamps)) * 1000.0
        seconds = stamps[-1] - stamps[0]
        build, paint = [], []
        for pose in poses[:: max(len(poses) // 60, 1)]:
            t0 = time.perf_counter()
            items = view.draw_list(pose)
            t1 = time.perf_counter()
            view.paint(window.surface, items, Hud(float(pose[3]), title="benchmark"))
            pygame.display.flip()
            t2 = time.perf_counter()
            build.append(t1 - t0)
            paint.append(t2 - t1)
    return RecordFpsTiming(
        width_px,
        height_px,
        scenario,
        driver,
        outcome.frames,
        seconds,
        outcome.frames / seconds if seconds > 0 else float("nan"),
        float(np.percentile(frame_ms, 50)),
        float(np.percentile(frame_ms, 95)),
        float(frame_ms.max()),
        float(np.median(build) * 1000.0),
        float(np.median(paint) * 1000.0),
    )


def format_record_fps(t: RecordFpsTiming) -> str:
    """A small table of the figures.

    Parameters
    ----------
    t
        The figures of :func:`time_record_fps`.
    """
    rows = [
        ("window", f"{t.width_px} x {t.height_px} px, SDL video driver {t.video_driver!r}"),
        ("scenario", t.scenario),
        ("frames / wall time", f"{t.frames} frames in {t.seconds:.2f} s"),
        ("frame rate", f"{t.fps:.1f} fps (target >= 30)"),
        (
            "frame time p50 / p95 / max",
            f"{t.frame_ms_p50:.1f} / {t.frame_ms_p95:.1f} / {t.frame_ms_max:.1f} ms",
        ),
        ("draw list (median)", f"{t.draw_list_ms:.2f} ms"),
        ("paint + flip (median)", f"{t.paint_ms:.2f} ms"),
    ]
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)
