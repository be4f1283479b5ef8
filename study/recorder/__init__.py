"""The driving-simulator window: people drive the study's streets and their runs are recorded.

Needs the optional ``record`` extra (pygame-ce) for the window, the keyboard and joysticks; the
rest (runs, sessions' bookkeeping, merging) is plain Python. See ``docs/recorder.md``.
"""

from study.recorder._pygame import MissingExtraError, require_pygame
from study.recorder.crowd import Crowd, CrowdSettings, Walker, pathway_bands_d_m
from study.recorder.drive import Drive, DriveSettings, world_seed
from study.recorder.inputs import (
    AxisCalibration,
    Calibration,
    ControlContext,
    ControlMapping,
    DriverInput,
    InputSource,
    JoystickLike,
    JoystickSource,
    KeyboardSettings,
    KeyboardSource,
    PedalCalibration,
    ScriptedSource,
    SimulatedDriverSource,
    calibrate_joystick,
    default_calibration,
    load_calibration,
    save_calibration,
)
from study.recorder.merge import merge_demonstrations
from study.recorder.session import (
    RECORDED_NOTE,
    ParticipantForm,
    SessionResult,
    SessionSettings,
    participant_plan,
    replay,
    run_session,
    screenshot_run,
)
from study.recorder.view import (
    HAZARD_HEIGHTS_M,
    PEDESTRIAN_COLOR,
    DrawItem,
    FirstPersonView,
    Hud,
    ViewSettings,
)
from study.recorder.window import (
    DriveOutcome,
    Screenshot,
    SimulatorWindow,
    WindowSettings,
    save_surface_png,
)

__all__ = [
    "HAZARD_HEIGHTS_M",
    "PEDESTRIAN_COLOR",
    "RECORDED_NOTE",
    "AxisCalibration",
    "Calibration",
    "ControlContext",
    "ControlMapping",
    "Crowd",
    "CrowdSettings",
    "DrawItem",
    "Drive",
    "DriveOutcome",
    "DriveSettings",
    "DriverInput",
    "FirstPersonView",
    "Hud",
    "InputSource",
    "JoystickLike",
    "JoystickSource",
    "KeyboardSettings",
    "KeyboardSource",
    "MissingExtraError",
    "ParticipantForm",
    "PedalCalibration",
    "Screenshot",
    "ScriptedSource",
    "SessionResult",
    "SessionSettings",
    "SimulatedDriverSource",
    "SimulatorWindow",
    "ViewSettings",
    "Walker",
    "WindowSettings",
    "calibrate_joystick",
    "default_calibration",
    "load_calibration",
    "merge_demonstrations",
    "participant_plan",
    "pathway_bands_d_m",
    "replay",
    "require_pygame",
    "run_session",
    "save_calibration",
    "save_surface_png",
    "screenshot_run",
    "world_seed",
]
