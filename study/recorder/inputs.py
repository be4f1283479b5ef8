"""Input sources of the driving-simulator window: wheel and pedals, gamepad, keyboard, scripts.

Every source answers the same two questions: what does the driver do now (a
:class:`DriverInput`: steering fraction, throttle and brake pedal), and is the device still
there (:attr:`InputSource.connected`). The session turns a :class:`DriverInput` into the plant's
command ``[accel_mps2, steer_rate_radps]`` with :class:`ControlMapping`, the same for every
source, so a scripted or simulated driver goes through exactly the path a person does.

Sign conventions: ``steer`` is a fraction of full lock, positive to the **left** (the road
frame's positive ``d`` and a counter-clockwise turn); pygame's axes are positive to the right.

Joystick sources read any object with pygame's ``Joystick`` methods (``get_axis``,
``get_numaxes``, ``get_instance_id``, ``get_name``), so tests use a fake one.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from preempt_base import InvalidInputError, ScenarioFileError
from preempt_base.atomic import atomic_write_text
from preempt_base.file_limits import check_row_count, read_limited_bytes
from preempt_base.json_output import to_json
from preempt_base.validation import require_range
from scenarios import _toml
from scenarios.documents import read_document
from scenarios.spec import ScenarioSpec
from scenarios.world import ObservedObject
from study.driver import DriverParams, SimulatedDriver
from study.recorder._pygame import require_pygame
from vehicle import VehicleParams

__all__ = [
    "CALIBRATION_FORMAT_VERSION",
    "AxisCalibration",
    "Calibration",
    "ControlContext",
    "ControlMapping",
    "DriverInput",
    "InputSource",
    "JoystickLike",
    "JoystickSource",
    "KeyboardSettings",
    "KeyboardSource",
    "PedalCalibration",
    "ScriptedSource",
    "SimulatedDriverSource",
    "calibrate_joystick",
    "default_calibration",
    "load_calibration",
    "save_calibration",
]

CALIBRATION_FORMAT_VERSION = 1


@dataclass(frozen=True)
class DriverInput:
    """What the driver does at one instant, device independent."""

    steer: float = 0.0
    """Steering-wheel position as a fraction of full lock, in [-1, 1], positive to the left."""
    throttle: float = 0.0
    """Throttle pedal travel, in [0, 1]."""
    brake: float = 0.0
    """Brake pedal travel, in [0, 1]."""

    def __post_init__(self) -> None:
        require_range("steer", self.steer, -1.0, 1.0, low_inclusive=True, high_inclusive=True)
        require_range("throttle", self.throttle, 0.0, 1.0, low_inclusive=True, high_inclusive=True)
        require_range("brake", self.brake, 0.0, 1.0, low_inclusive=True, high_inclusive=True)


def _clip(value: float, low: float, high: float) -> float:
    return min(max(float(value), low), high)


@dataclass(frozen=True)
class ControlMapping:
    """How pedals and wheel become the plant's command (one mapping for every source).

    Full lock of the wheel is the car's full road-wheel angle; full throttle is the car's
    largest acceleration and a fully pressed brake its emergency deceleration. With neither
    pedal pressed the car coasts down at ``coast_decel_mps2`` (engine braking and rolling
    resistance), blended out as the throttle is pressed, so the map is invertible
    (:meth:`input_for_command`), which lets a simulated driver use the same path.
    """

    coast_decel_mps2: float = 0.4
    """Deceleration with both pedals released [m/s^2]."""

    def __post_init__(self) -> None:
        require_range("coast_decel_mps2", self.coast_decel_mps2, 0.0, 5.0, low_inclusive=True, unit="m/s^2")

    def accel_mps2(self, driver_input: DriverInput, vehicle: VehicleParams) -> float:
        """Longitudinal acceleration commanded by the pedals [m/s^2].

        Parameters
        ----------
        driver_input
            Pedals and wheel now.
        vehicle
            The ego vehicle (its acceleration limits).
        """
        t, b = driver_input.throttle, driver_input.brake
        return (
            t * vehicle.max_accel_mps2
            - (1.0 - t) * self.coast_decel_mps2
            - b * (vehicle.max_emergency_decel_mps2 - self.coast_decel_mps2)
        )

    def command(
        self, driver_input: DriverInput, commanded_steer_rad: float, vehicle: VehicleParams, dt_s: float
    ) -> np.ndarray:
        """The plant command ``[accel_mps2, steer_rate_radps]``.

        The steering rate is the one that brings the commanded road-wheel angle to the wheel's
        position within one control period; the plant then applies its own rate limit.

        Parameters
        ----------
        driver_input
            Pedals and wheel now.
        commanded_steer_rad
            The steering angle the plant was last commanded to [rad].
        vehicle
            The ego vehicle (its limits).
        dt_s
            Control period [s].
        """
        target = driver_input.steer * vehicle.max_steer_rad
        return np.array([self.accel_mps2(driver_input, vehicle), (target - commanded_steer_rad) / dt_s])

    def input_for_command(
        self,
        command: Sequence[float] | np.ndarray,
        commanded_steer_rad: float,
        vehicle: VehicleParams,
        dt_s: float,
    ) -> DriverInput:
        """The pedals and wheel that produce ``command`` (clipped to what the pedals can do).

        Parameters
        ----------
        command
            Plant command ``[accel_mps2, steer_rate_radps]``.
        commanded_steer_rad
            The steering angle the plant was last commanded to [rad].
        vehicle
            The ego vehicle (its limits).
        dt_s
            Control period [s].
        """
        accel, rate = float(command[0]), float(command[1])
        steer = _clip((commanded_steer_rad + rate * dt_s) / vehicle.max_steer_rad, -1.0, 1.0)
        if accel >= -self.coast_decel_mps2:
            throttle = (accel + self.coast_decel_mps2) / (vehicle.max_accel_mps2 + self.coast_decel_mps2)
            return DriverInput(steer, _clip(throttle, 0.0, 1.0), 0.0)
        span = vehicle.max_emergency_decel_mps2 - self.coast_decel_mps2
        brake = 1.0 if span <= 0.0 else (-accel - self.coast_decel_mps2) / span
        return DriverInput(steer, 0.0, _clip(brake, 0.0, 1.0))


@dataclass(frozen=True)
class ControlContext:
    """What a source may look at when asked for the next input (scripted sources use it)."""

    t_s: float
    """Time since the run's start [s]."""
    dt_s: float
    """Control period [s]."""
    state: np.ndarray
    """Ego Cartesian state ``(x, y, heading, speed, steer)``."""
    visible: tuple[ObservedObject, ...]
    """What the driver sees now (the visibility model's answer)."""
    commanded_steer_rad: float
    """Road-wheel angle commanded so far [rad]."""
    vehicle: VehicleParams
    """The driven car."""
    mapping: ControlMapping
    """The pedal/wheel map of the session."""


class InputSource:
    """Base class of the input sources (a keyboard, joystick, script or simulated driver).

    The session calls :meth:`start_run` before each run, :meth:`handle_event` for every SDL
    event, :meth:`update` once per rendered frame and :meth:`read` once per control period.
    """

    name = "input"
    """Short label stored in the manifest."""

    @property
    def connected(self) -> bool:
        """Whether the device is present; a session pauses while it is not."""
        return True

    @property
    def device_name(self) -> str:
        """Name of the physical device (or of the script)."""
        return self.name

    def start_run(self, spec: ScenarioSpec, vehicle: VehicleParams) -> None:
        """A new run of ``spec`` starts (scripted sources restart; devices re-centre nothing).

        Parameters
        ----------
        spec
            The scenario of the run.
        vehicle
            The ego vehicle of the run.
        """

    def handle_event(self, event: object) -> None:
        """React to one SDL event (key presses, device added or removed).

        Parameters
        ----------
        event
            A pygame (SDL) event.
        """

    def update(self, frame_dt_s: float) -> None:
        """Advance internal filters by one rendered frame of ``frame_dt_s`` seconds.

        Parameters
        ----------
        frame_dt_s
            Duration of the frame [s].
        """

    def read(self, context: ControlContext) -> DriverInput:
        """The driver's input now.

        Parameters
        ----------
        context
            The run's time, the ego's state and the scenario (:class:`ControlContext`).
        """
        raise NotImplementedError


# Keyboard ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class KeyboardSettings:
    """Rates of the keyboard's virtual wheel and pedals (keys are on/off; the rates smooth them)."""

    steer_rate_per_s: float = 0.15
    """How fast a held arrow key turns the virtual wheel [full lock per second]. Full lock is
    35 degrees at the road wheels, so a street's lane change (about 3 degrees) takes a short
    tap and a held key makes a smooth, growing turn rather than a jerk."""
    steer_return_per_s: float = 0.3
    """How fast the wheel returns to centre when no arrow key is held [full lock per second]."""
    pedal_rate_per_s: float = 2.5
    """How fast a pedal goes down or up when its key is pressed or released [travel per second]."""
    max_throttle: float = 0.6
    """Travel of the throttle with its key held (a full-throttle key makes jerky demonstrations)."""

    def __post_init__(self) -> None:
        require_range("steer_rate_per_s", self.steer_rate_per_s, 0.0, 100.0, unit="1/s")
        require_range(
            "steer_return_per_s", self.steer_return_per_s, 0.0, 100.0, low_inclusive=True, unit="1/s"
        )
        require_range("pedal_rate_per_s", self.pedal_rate_per_s, 0.0, 100.0, unit="1/s")
        require_range("max_throttle", self.max_throttle, 0.0, 1.0, high_inclusive=True)


def _towards(value: float, target: float, step: float) -> float:
    if value < target:
        return min(value + step, target)
    return max(value - step, target)


class KeyboardSource(InputSource):
    """Arrow keys (or WASD): left/right turn a rate-limited virtual wheel.

    Up is the throttle, down the brake. Key state follows the KEYDOWN/KEYUP events the source is given.

    Parameters
    ----------
    settings
        Rates of the virtual wheel and pedals; the defaults when None.
    """

    name = "keyboard"

    def __init__(self, settings: KeyboardSettings | None = None) -> None:
        pygame = require_pygame()
        self.settings = settings if settings is not None else KeyboardSettings()
        self._pygame = pygame
        self._keys = {
            "left": {pygame.K_LEFT, pygame.K_a},
            "right": {pygame.K_RIGHT, pygame.K_d},
            "throttle": {pygame.K_UP, pygame.K_w},
            "brake": {pygame.K_DOWN, pygame.K_s, pygame.K_SPACE},
        }
        self._held: set[int] = set()
        self.steer = 0.0
        """Position of the virtual wheel, positive left."""
        self.throttle = 0.0
        """Throttle travel."""
        self.brake = 0.0
        """Brake travel."""

    def _down(self, action: str) -> bool:
        return bool(self._held & self._keys[action])

    def start_run(self, spec: ScenarioSpec, vehicle: VehicleParams) -> None:
        """Prepare for a new run of ``spec`` driven with ``vehicle``.

        Parameters
        ----------
        spec
            The scenario of the run.
        vehicle
            The ego vehicle of the run.
        """
        self._held.clear()
        self.steer = self.throttle = self.brake = 0.0

    def handle_event(self, event: object) -> None:
        """Take one SDL event (key, axis, button, device added or removed).

        Parameters
        ----------
        event
            A pygame (SDL) event.
        """
        etype = getattr(event, "type", None)
        if etype == self._pygame.KEYDOWN:
            self._held.add(int(event.key))  # type: ignore[attr-defined]
        elif etype == self._pygame.KEYUP:
            self._held.discard(int(event.key))  # type: ignore[attr-defined]

    def update(self, frame_dt_s: float) -> None:
        """Advance time-dependent state (rate-limited steering) by ``frame_dt_s`` [s].

        Parameters
        ----------
        frame_dt_s
            Duration of the frame [s].
        """
        s, dt = self.settings, max(float(frame_dt_s), 0.0)
        left, right = self._down("left"), self._down("right")
        if left and not right:
            self.steer = min(self.steer + s.steer_rate_per_s * dt, 1.0)
        elif right and not left:
            self.steer = max(self.steer - s.steer_rate_per_s * dt, -1.0)
        else:
            self.steer = _towards(self.steer, 0.0, s.steer_return_per_s * dt)
        step = s.pedal_rate_per_s * dt
        self.throttle = _towards(self.throttle, s.max_throttle if self._down("throttle") else 0.0, step)
        self.brake = _towards(self.brake, 1.0 if self._down("brake") else 0.0, step)

    def read(self, context: ControlContext) -> DriverInput:
        """The driver's input now.

        Parameters
        ----------
        context
            The run's time, the ego's state and the scenario (:class:`ControlContext`).
        """
        return DriverInput(self.steer, self.throttle, self.brake)


# Joysticks --------------------------------------------------------------------------------
class JoystickLike(Protocol):
    """The part of ``pygame.joystick.JoystickType`` the sources use."""

    def get_axis(self, axis_number: int) -> float:
        """Position of axis ``axis_number``, in [-1, 1].

        Parameters
        ----------
        axis_number
            Index of the axis.
        """

    def get_numaxes(self) -> int:
        """Number of axes."""

    def get_instance_id(self) -> int:
        """SDL instance id of the device."""

    def get_name(self) -> str:
        """Device name as SDL reports it."""


@dataclass(frozen=True)
class AxisCalibration:
    """The steering axis: which one, and its raw readings at centre and at full lock."""

    axis: int = 0
    """Axis index on the device."""
    centre: float = 0.0
    """Raw reading with the wheel centred."""
    full_left: float = -1.0
    """Raw reading at full left lock."""
    full_right: float = 1.0
    """Raw reading at full right lock."""
    deadzone: float = 0.0
    """Fraction of travel around the centre read as zero (gamepad sticks rest off-centre)."""
    exponent: float = 1.0
    """Response curve: steering = travel ** exponent. A wheel is linear (1); a gamepad stick
    has a short throw, and an exponent above 1 gives it a wheel's fine control near centre."""

    def __post_init__(self) -> None:
        _check_axis(self.axis)
        require_range("exponent", self.exponent, 0.2, 5.0, low_inclusive=True, high_inclusive=True)
        for name in ("centre", "full_left", "full_right"):
            require_range(name, getattr(self, name), -1.5, 1.5, low_inclusive=True, high_inclusive=True)
        if (self.full_left - self.centre) * (self.full_right - self.centre) >= 0.0:
            raise InvalidInputError(
                f"steering axis {self.axis}: full_left ({self.full_left:g}) and full_right "
                f"({self.full_right:g}) must lie on opposite sides of centre ({self.centre:g})"
            )
        require_range("deadzone", self.deadzone, 0.0, 0.9, low_inclusive=True)

    def steer(self, raw: float) -> float:
        """Steering fraction (positive left) for a raw reading.

        Parameters
        ----------
        raw
            Raw axis reading, in [-1, 1].
        """
        full = self.full_left if (raw - self.centre) * (self.full_left - self.centre) > 0 else self.full_right
        travel = _clip((raw - self.centre) / (full - self.centre), 0.0, 1.0)
        travel = 0.0 if travel <= self.deadzone else (travel - self.deadzone) / (1.0 - self.deadzone)
        travel = travel**self.exponent
        return travel if full == self.full_left else -travel


@dataclass(frozen=True)
class PedalCalibration:
    """A pedal (or trigger) axis: which one, and its raw readings released and fully pressed."""

    axis: int = 2
    """Axis index on the device."""
    rest: float = 1.0
    """Raw reading with the pedal released."""
    full: float = -1.0
    """Raw reading with the pedal fully pressed."""
    deadzone: float = 0.02
    """Fraction of travel read as zero (a foot resting on the pedal)."""

    def __post_init__(self) -> None:
        _check_axis(self.axis)
        require_range("rest", self.rest, -1.5, 1.5, low_inclusive=True, high_inclusive=True)
        require_range("full", self.full, -1.5, 1.5, low_inclusive=True, high_inclusive=True)
        if self.rest == self.full:
            raise InvalidInputError(
                f"pedal axis {self.axis}: rest and full readings must differ, both {self.rest:g}"
            )
        require_range("deadzone", self.deadzone, 0.0, 0.9, low_inclusive=True)

    def travel(self, raw: float) -> float:
        """Pedal travel in [0, 1] for a raw reading.

        Parameters
        ----------
        raw
            Raw axis reading, in [-1, 1].
        """
        value = _clip((raw - self.rest) / (self.full - self.rest), 0.0, 1.0)
        return 0.0 if value <= self.deadzone else (value - self.deadzone) / (1.0 - self.deadzone)


def _check_axis(axis: int) -> None:
    if not isinstance(axis, int) or isinstance(axis, bool) or not 0 <= axis < 64:
        raise InvalidInputError(f"axis index must be an integer in [0, 63], got {axis!r}")


@dataclass(frozen=True)
class Calibration:
    """Which axes of a wheel or gamepad steer, accelerate and brake, and their ranges."""

    kind: str = "wheel"
    """``"wheel"`` (wheel with pedals) or ``"gamepad"``."""
    steering: AxisCalibration = field(default_factory=AxisCalibration)
    """The steering axis."""
    throttle: PedalCalibration = field(default_factory=lambda: PedalCalibration(axis=2))
    """The throttle axis."""
    brake: PedalCalibration = field(default_factory=lambda: PedalCalibration(axis=3))
    """The brake axis."""
    wheel_range_deg: float = 900.0
    """Lock-to-lock rotation of the wheel [deg] (documentation; the axis covers it all)."""
    device: str = ""
    """Name of the device the calibration was made with."""

    def __post_init__(self) -> None:
        if self.kind not in ("wheel", "gamepad"):
            raise InvalidInputError(f"calibration kind must be 'wheel' or 'gamepad', got {self.kind!r}")
        axes = [self.steering.axis, self.throttle.axis, self.brake.axis]
        if len(set(axes)) != 3:
            raise InvalidInputError(f"steering, throttle and brake must use different axes, got {axes}")
        require_range("wheel_range_deg", self.wheel_range_deg, 0.0, 3600.0, unit="deg")

    def to_dict(self) -> dict:
        """A TOML/JSON-friendly description (what :func:`save_calibration` writes)."""
        return {"format_version": CALIBRATION_FORMAT_VERSION, **asdict(self)}


def default_calibration(kind: str = "wheel") -> Calibration:
    """Defaults for a Logitech G29-class wheel (``"wheel"``) or an Xbox-layout gamepad.

    G29 under SDL: axis 0 is the wheel (-1 full left, +1 full right over 900 degrees), axes 2
    and 3 the throttle and brake pedals, reading +1 released and -1 fully pressed (axis 1 is
    the clutch). Xbox layout: left stick x (axis 0) steers, right trigger (axis 5) accelerates,
    left trigger (axis 4) brakes; triggers read -1 released and +1 pressed; the stick's
    response is curved (exponent 2.5) for fine control near centre.

    Parameters
    ----------
    kind
        ``"wheel"`` or ``"gamepad"``.
    """
    if kind == "wheel":
        return Calibration("wheel", device="Logitech G29 (defaults)")
    if kind == "gamepad":
        return Calibration(
            "gamepad",
            AxisCalibration(0, 0.0, -1.0, 1.0, deadzone=0.08, exponent=2.5),
            PedalCalibration(5, -1.0, 1.0),
            PedalCalibration(4, -1.0, 1.0),
            wheel_range_deg=180.0,
            device="gamepad (defaults)",
        )
    raise InvalidInputError(f"calibration kind must be 'wheel' or 'gamepad', got {kind!r}")


def save_calibration(calibration: Calibration, path: str | os.PathLike) -> Path:
    """Write a calibration as TOML (or JSON by suffix), atomically; returns the path.

    Parameters
    ----------
    calibration
        The calibration to write.
    path
        A ``.toml`` or ``.json`` file.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".toml":
        text = _toml.dumps(calibration.to_dict())
    elif suffix == ".json":
        text = to_json(calibration.to_dict(), indent=2) + "\n"
    else:
        raise InvalidInputError(f"calibration files must end in .toml or .json, got {path.name!r}")
    return atomic_write_text(path, text)


def load_calibration(path: str | os.PathLike) -> Calibration:
    """Read a calibration file written by :func:`save_calibration`.

    Parameters
    ----------
    path
        A calibration TOML or JSON file.

    Raises
    ------
    ScenarioFileError
        Missing or unparsable file, wrong version, or a field out of range (named in the message).
    """
    path = Path(path)
    data = read_document(path, "calibration file")
    if not isinstance(data, dict):
        raise ScenarioFileError(f"{path}: top level must be a table")
    version = data.get("format_version", CALIBRATION_FORMAT_VERSION)
    if version != CALIBRATION_FORMAT_VERSION:
        raise ScenarioFileError(
            f"{path}: unsupported calibration format_version {version!r}; this build reads "
            f"{CALIBRATION_FORMAT_VERSION}"
        )

    def part(key: str, kind: type[AxisCalibration] | type[PedalCalibration], default: dict) -> Any:
        table = data.get(key, default)
        if not isinstance(table, dict):
            raise ScenarioFileError(f"{path}: field {key!r}: must be a table, got "
                                    f"{type(table).__name__} {table!r}")
        try:
            return kind(**table)
        except (InvalidInputError, TypeError) as error:
            # The value checks name the key inside the table (e.g. "centre must be a number").
            raise ScenarioFileError(f"{path}: field {key!r}: {error}") from None

    steering = part("steering", AxisCalibration, {})
    throttle, brake = part("throttle", PedalCalibration, {"axis": 2}), part("brake", PedalCalibration,
                                                                            {"axis": 3})
    wheel_range = data.get("wheel_range_deg", 900.0)
    if isinstance(wheel_range, int) and not isinstance(wheel_range, bool):
        wheel_range = float(wheel_range)  # as the field's type; anything else Calibration refuses
    try:
        return Calibration(
            kind=data.get("kind", "wheel"),
            steering=steering,
            throttle=throttle,
            brake=brake,
            wheel_range_deg=wheel_range,
            device=str(data.get("device", "")),
        )
    except (InvalidInputError, TypeError) as error:
        raise ScenarioFileError(f"{path}: {error}") from None


class JoystickSource(InputSource):
    """A wheel with pedals or a gamepad read through SDL's joystick API.

    Parameters
    ----------
    joystick
        The opened device (``pygame.joystick.Joystick(i)``), or ``None`` to wait for one.
    calibration
        Axis assignment and ranges.
    open_device
        Opens a device by index when SDL reports one added (default ``pygame.joystick.Joystick``).
    """

    def __init__(
        self,
        joystick: JoystickLike | None,
        calibration: Calibration,
        open_device: Callable[[int], JoystickLike] | None = None,
    ) -> None:
        self.calibration = calibration
        self.name = calibration.kind
        self._joystick = joystick
        self._open = open_device
        self._last = DriverInput()
        self._device_name = joystick.get_name() if joystick is not None else calibration.device

    @property
    def connected(self) -> bool:
        """True while the device is plugged in."""
        return self._joystick is not None

    @property
    def device_name(self) -> str:
        """Name of the device, for the screen and the manifest."""
        return self._device_name

    def handle_event(self, event: object) -> None:
        """Take one SDL event (key, axis, button, device added or removed).

        Parameters
        ----------
        event
            A pygame (SDL) event.
        """
        pygame = require_pygame()
        etype = getattr(event, "type", None)
        if etype == pygame.JOYDEVICEREMOVED and self._joystick is not None:
            if int(event.instance_id) == self._joystick.get_instance_id():  # type: ignore[attr-defined]
                self._joystick = None
        elif etype == pygame.JOYDEVICEADDED and self._joystick is None:
            opener = self._open if self._open is not None else pygame.joystick.Joystick
            try:
                device = opener(int(event.device_index))  # type: ignore[attr-defined]
            except pygame.error:
                return
            if device.get_numaxes() > max(
                self.calibration.steering.axis, self.calibration.throttle.axis, self.calibration.brake.axis
            ):
                self._joystick = device
                self._device_name = device.get_name()

    def read(self, context: ControlContext | None = None) -> DriverInput:
        """The wheel and pedals now; the last good reading if the device just vanished.

        Parameters
        ----------
        context
            Unused: a device needs no context (accepted for :class:`InputSource`).
        """
        if self._joystick is None:
            return self._last
        c, device = self.calibration, self._joystick
        try:
            steer_raw, throttle_raw, brake_raw = (
                float(device.get_axis(c.steering.axis)),
                float(device.get_axis(c.throttle.axis)),
                float(device.get_axis(c.brake.axis)),
            )
        except Exception:  # pygame.error once SDL has closed the device
            self._joystick = None
            return self._last
        self._last = DriverInput(
            c.steering.steer(steer_raw), c.throttle.travel(throttle_raw), c.brake.travel(brake_raw)
        )
        return self._last


def calibrate_joystick(
    joystick: JoystickLike, confirm: Callable[[str], None], kind: str = "wheel", min_change: float = 0.3
) -> Calibration:
    """Find the steering, throttle and brake axes by asking the person to move each in turn.

    Parameters
    ----------
    joystick
        The device.
    confirm
        Shows a prompt and returns once the person confirms (button or Enter); the window's
        implementation keeps pumping SDL events meanwhile.
    kind
        ``"wheel"`` or ``"gamepad"``.
    min_change
        Smallest change of a raw reading that counts as moving an axis.

    Raises
    ------
    InvalidInputError
        When a step moved no (unused) axis by ``min_change``.
    """

    def snapshot() -> np.ndarray:
        return np.array([joystick.get_axis(i) for i in range(joystick.get_numaxes())], dtype=float)

    def moved(reading: np.ndarray, rest: np.ndarray, taken: set[int], what: str) -> int:
        change = np.abs(reading - rest)
        change[list(taken)] = 0.0
        axis = int(np.argmax(change)) if change.size else -1
        if axis < 0 or change[axis] < min_change:
            raise InvalidInputError(
                f"calibration: no axis moved by {min_change:g} or more while {what}; "
                "check the device and try again"
            )
        return axis

    wheel = "wheel" if kind == "wheel" else "left stick"
    pedal = "pedal" if kind == "wheel" else "trigger"
    confirm(f"Centre the {wheel} and release every {pedal}, then press a button (or Enter)")
    rest = snapshot()
    confirm(f"Turn the {wheel} fully LEFT and hold it, then press a button")
    left = snapshot()
    steer_axis = moved(left, rest, set(), f"turning the {wheel} left")
    confirm(f"Turn the {wheel} fully RIGHT and hold it, then press a button")
    right = snapshot()
    confirm(f"Press the THROTTLE {pedal} fully and hold it, then press a button")
    throttle_snap = snapshot()
    throttle_axis = moved(throttle_snap, rest, {steer_axis}, f"pressing the throttle {pedal}")
    confirm(f"Press the BRAKE {pedal} fully and hold it, then press a button")
    brake_snap = snapshot()
    brake_axis = moved(brake_snap, rest, {steer_axis, throttle_axis}, f"pressing the brake {pedal}")
    return Calibration(
        kind,
        AxisCalibration(
            steer_axis,
            float(rest[steer_axis]),
            float(left[steer_axis]),
            float(right[steer_axis]),
            deadzone=0.0 if kind == "wheel" else 0.08,
            exponent=1.0 if kind == "wheel" else 2.5,
        ),
        PedalCalibration(throttle_axis, float(rest[throttle_axis]), float(throttle_snap[throttle_axis])),
        PedalCalibration(brake_axis, float(rest[brake_axis]), float(brake_snap[brake_axis])),
        wheel_range_deg=900.0 if kind == "wheel" else 180.0,
        device=joystick.get_name(),
    )


# Scripted sources -------------------------------------------------------------------------
class ScriptedSource(InputSource):
    """Inputs from a command file, held from each row's time until the next (every run restarts).

    The file is CSV with the header ``t_s,steer,throttle,brake`` (times strictly increasing,
    values in the :class:`DriverInput` ranges); blank lines and lines starting with ``#`` are
    skipped.

    Parameters
    ----------
    path
        A command file (CSV: ``t_s, steer, throttle, brake``).
    """

    name = "script"

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        raw = read_limited_bytes(self.path, "command file", ScenarioFileError)
        check_row_count(raw, self.path, "command file", ScenarioFileError)
        try:
            text = raw.decode("utf-8")
            lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
            rows = list(csv.reader(lines))
        except (UnicodeDecodeError, csv.Error) as error:
            raise ScenarioFileError(f"{self.path}: cannot read command file: {error}") from None
        expected = ["t_s", "steer", "throttle", "brake"]
        if not rows or [c.strip() for c in rows[0]] != expected:
            raise ScenarioFileError(f"{self.path}: the header must be {','.join(expected)}")
        times: list[float] = []
        inputs: list[DriverInput] = []
        for line, row in enumerate(rows[1:], start=1):
            try:
                if len(row) != 4:
                    raise InvalidInputError(f"{len(row)} fields, expected 4")
                t, steer, throttle, brake = (float(v) for v in row)
                if not math.isfinite(t) or (times and t <= times[-1]):
                    raise InvalidInputError(f"t_s {t:g} must be finite and after the previous row")
                inputs.append(DriverInput(steer, throttle, brake))
            except (InvalidInputError, ValueError) as error:
                raise ScenarioFileError(f"{self.path} row {line}: {error}") from None
            times.append(t)
        if not inputs:
            raise ScenarioFileError(f"{self.path}: no commands after the header")
        self._times = np.asarray(times)
        self._inputs = inputs

    @property
    def device_name(self) -> str:
        """Name of the device, for the screen and the manifest."""
        return str(self.path)

    def read(self, context: ControlContext) -> DriverInput:
        """The driver's input now.

        Parameters
        ----------
        context
            The run's time, the ego's state and the scenario (:class:`ControlContext`).
        """
        k = int(np.searchsorted(self._times, context.t_s + 1e-9, side="right")) - 1
        return DriverInput() if k < 0 else self._inputs[k]


class SimulatedDriverSource(InputSource):
    """A :class:`~study.SimulatedDriver` at the wheel.

    Its command is turned into wheel and pedal positions (:meth:`ControlMapping.input_for_command`) and goes
    the person's way.

    Parameters
    ----------
    params
        The simulated driver; the defaults of :class:`~study.DriverParams` when None.
    seed
        Seed (or generator) of the driver's noise.
    """

    name = "simulated"

    def __init__(self, params: DriverParams | None = None, seed: int | np.random.Generator = 0) -> None:
        self.params = params if params is not None else DriverParams()
        self._rng = np.random.default_rng(seed)
        self._driver: SimulatedDriver | None = None

    def start_run(self, spec: ScenarioSpec, vehicle: VehicleParams) -> None:
        """Prepare for a new run of ``spec`` driven with ``vehicle``.

        Parameters
        ----------
        spec
            The scenario of the run.
        vehicle
            The ego vehicle of the run.
        """
        self._driver = SimulatedDriver(self.params, spec, self._rng, vehicle)

    def read(self, context: ControlContext) -> DriverInput:
        """The driver's input now.

        Parameters
        ----------
        context
            The run's time, the ego's state and the scenario (:class:`ControlContext`).
        """
        if self._driver is None:
            raise InvalidInputError("SimulatedDriverSource.read called before start_run")
        command = self._driver.act(context.state, list(context.visible), context.t_s)
        return context.mapping.input_for_command(
            command, context.commanded_steer_rad, context.vehicle, context.dt_s
        )
