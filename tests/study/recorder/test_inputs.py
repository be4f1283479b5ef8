"""Input sources: keyboard and joystick mappings from synthetic SDL events, the pedal map,
calibration files and the interactive calibration, command files."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from preempt_base import InvalidInputError, ScenarioFileError
from study.recorder import (
    AxisCalibration,
    Calibration,
    ControlContext,
    ControlMapping,
    DriverInput,
    JoystickSource,
    KeyboardSettings,
    KeyboardSource,
    PedalCalibration,
    ScriptedSource,
    calibrate_joystick,
    default_calibration,
    load_calibration,
    save_calibration,
)
from tests.study.recorder.conftest import FakeJoystick, pygame
from vehicle import VehicleParams


def key(kind: int, code: int) -> pygame.event.Event:
    return pygame.event.Event(kind, key=code)


def context(t_s: float = 0.0) -> ControlContext:
    return ControlContext(t_s, 0.1, np.zeros(5), (), 0.0, VehicleParams(), ControlMapping())


# Keyboard ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("keys", "seconds", "expected_steer"),
    [
        ((pygame.K_LEFT,), 0.5, 0.075),  # 0.15 full lock per second
        ((pygame.K_a,), 0.5, 0.075),
        ((pygame.K_RIGHT,), 0.5, -0.075),
        ((pygame.K_d,), 2.0, -0.3),
        ((pygame.K_LEFT,), 8.0, 1.0),  # saturates at full lock
        ((pygame.K_LEFT, pygame.K_RIGHT), 1.0, 0.0),  # both held: back to centre
        ((), 1.0, 0.0),
    ],
)
def test_keyboard_steering_is_rate_limited(keys, seconds, expected_steer):
    source = KeyboardSource()
    for code in keys:
        source.handle_event(key(pygame.KEYDOWN, code))
    for _ in range(round(seconds / 0.01)):
        source.update(0.01)
    assert source.read(context()).steer == pytest.approx(expected_steer, abs=1e-9)


def test_keyboard_steering_returns_to_centre_when_released():
    source = KeyboardSource(KeyboardSettings(steer_rate_per_s=0.6, steer_return_per_s=1.2))
    source.handle_event(key(pygame.KEYDOWN, pygame.K_LEFT))
    source.update(1.0)
    assert source.steer == pytest.approx(0.6)
    source.handle_event(key(pygame.KEYUP, pygame.K_LEFT))
    source.update(0.25)
    assert source.steer == pytest.approx(0.3)
    source.update(1.0)
    assert source.steer == 0.0


@pytest.mark.parametrize(
    ("code", "seconds", "throttle", "brake"),
    [
        (pygame.K_UP, 0.1, 0.25, 0.0),  # pedal rate 2.5 per second
        (pygame.K_UP, 1.0, 0.6, 0.0),  # held throttle stops at max_throttle
        (pygame.K_w, 1.0, 0.6, 0.0),
        (pygame.K_DOWN, 0.2, 0.0, 0.5),
        (pygame.K_SPACE, 1.0, 0.0, 1.0),
    ],
)
def test_keyboard_pedals(code, seconds, throttle, brake):
    source = KeyboardSource()
    source.handle_event(key(pygame.KEYDOWN, code))
    source.update(seconds)
    value = source.read(context())
    assert (value.throttle, value.brake) == (pytest.approx(throttle), pytest.approx(brake))


def test_keyboard_unrelated_keys_do_nothing():
    source = KeyboardSource()
    source.handle_event(key(pygame.KEYDOWN, pygame.K_q))
    source.handle_event(pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=1, pos=(0, 0)))
    source.update(1.0)
    assert source.read(context()) == DriverInput()


# Joysticks --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("axes", "expected"),
    [
        # G29 defaults: axis 0 wheel (-1 full left), axes 2/3 throttle/brake (+1 released).
        ({0: 0.0, 2: 1.0, 3: 1.0}, (0.0, 0.0, 0.0)),
        ({0: -1.0, 2: 1.0, 3: 1.0}, (1.0, 0.0, 0.0)),
        ({0: 0.5, 2: 1.0, 3: 1.0}, (-0.5, 0.0, 0.0)),
        ({0: 0.0, 2: -1.0, 3: 1.0}, (0.0, 1.0, 0.0)),
        ({0: 0.0, 2: 0.0, 3: 1.0}, (0.0, (0.5 - 0.02) / 0.98, 0.0)),
        ({0: 0.0, 2: 1.0, 3: -1.0}, (0.0, 0.0, 1.0)),
        ({0: 0.0, 2: 0.99, 3: 1.0}, (0.0, 0.0, 0.0)),  # inside the pedal deadzone
    ],
)
def test_wheel_mapping_g29_defaults(axes, expected):
    joystick = FakeJoystick()
    for axis, value in axes.items():
        joystick.axes[axis] = value
    value = JoystickSource(joystick, default_calibration("wheel")).read(context())
    assert (value.steer, value.throttle, value.brake) == pytest.approx(expected)


@pytest.mark.parametrize(
    ("axes", "expected"),
    [
        ({0: 0.0, 4: -1.0, 5: -1.0}, (0.0, 0.0, 0.0)),  # triggers read -1 released
        ({0: 0.05, 4: -1.0, 5: -1.0}, (0.0, 0.0, 0.0)),  # stick inside its deadzone
        ({0: -1.0, 4: -1.0, 5: 1.0}, (1.0, 1.0, 0.0)),
        ({0: 0.54, 4: 0.0, 5: -1.0}, (-(((0.54 - 0.08) / 0.92) ** 2.5), 0.0, (0.5 - 0.02) / 0.98)),
        ({0: -1.0, 4: -1.0, 5: -1.0}, (1.0, 0.0, 0.0)),  # the curve keeps full lock at full stick
    ],
)
def test_gamepad_mapping_defaults(axes, expected):
    joystick = FakeJoystick()
    for axis, value in axes.items():
        joystick.axes[axis] = value
    value = JoystickSource(joystick, default_calibration("gamepad")).read(context())
    assert (value.steer, value.throttle, value.brake) == pytest.approx(expected)


def test_unplugging_and_replugging_a_joystick(fake_joystick):
    replacement = FakeJoystick(instance_id=9, name="Fake G29 again")
    opened = []

    def open_device(index: int) -> FakeJoystick:
        opened.append(index)
        return replacement

    source = JoystickSource(fake_joystick, default_calibration("wheel"), open_device)
    fake_joystick.axes[0] = -0.5
    held = source.read(context())
    assert source.connected and held.steer == pytest.approx(0.5)
    source.handle_event(pygame.event.Event(pygame.JOYDEVICEREMOVED, instance_id=3))  # another device
    assert source.connected
    source.handle_event(pygame.event.Event(pygame.JOYDEVICEREMOVED, instance_id=7))
    assert not source.connected
    assert source.read(context()) == held  # the last good reading, no exception
    source.handle_event(pygame.event.Event(pygame.JOYDEVICEADDED, device_index=2))
    assert source.connected and opened == [2] and source.device_name == "Fake G29 again"


def test_a_device_failing_to_read_counts_as_unplugged(fake_joystick):
    source = JoystickSource(fake_joystick, default_calibration("wheel"))
    source.read(context())
    fake_joystick.broken = True
    source.read(context())
    assert not source.connected


# Pedal map ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("driver_input", "accel"),
    [
        (DriverInput(0.0, 1.0, 0.0), 3.0),  # full throttle: max_accel
        (DriverInput(0.0, 0.0, 0.0), -0.4),  # coasting
        (DriverInput(0.0, 0.0, 1.0), -8.0),  # full brake: emergency deceleration
        (DriverInput(0.0, 0.5, 0.0), 0.5 * 3.0 - 0.5 * 0.4),
    ],
)
def test_pedal_map(driver_input, accel):
    assert ControlMapping().accel_mps2(driver_input, VehicleParams()) == pytest.approx(accel)


def test_wheel_maps_to_a_rate_reaching_the_angle_in_one_period():
    vehicle = VehicleParams()
    command = ControlMapping().command(DriverInput(0.5, 0.0, 0.0), 0.1, vehicle, 0.1)
    assert command[1] == pytest.approx((0.5 * vehicle.max_steer_rad - 0.1) / 0.1)


@given(
    steer=st.floats(-1.0, 1.0),
    pedal=st.floats(0.0, 1.0),
    braking=st.booleans(),
    commanded=st.floats(-0.6, 0.6),
)
def test_pedal_map_inverts(steer, pedal, braking, commanded):
    vehicle, mapping = VehicleParams(), ControlMapping()
    driver_input = DriverInput(steer, 0.0, pedal) if braking else DriverInput(steer, pedal, 0.0)
    command = mapping.command(driver_input, commanded, vehicle, 0.1)
    back = mapping.input_for_command(command, commanded, vehicle, 0.1)
    assert back.steer == pytest.approx(steer, abs=1e-9)
    assert mapping.accel_mps2(back, vehicle) == pytest.approx(command[0], abs=1e-9)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [("steer", 1.5, "steer must lie in"), ("throttle", -0.1, "throttle"), ("brake", math.nan, "brake")],
)
def test_driver_input_validation(field, value, match):
    with pytest.raises(InvalidInputError, match=match):
        DriverInput(**{field: value})


# Calibration ------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_calibration_file_round_trip(tmp_path, suffix):
    calibration = Calibration(
        "wheel",
        AxisCalibration(1, 0.02, -0.97, 0.95),
        PedalCalibration(4, 0.9, -0.8),
        PedalCalibration(5, 1.0, -1.0, deadzone=0.05),
        device="My wheel",
    )
    path = save_calibration(calibration, tmp_path / f"wheel{suffix}")
    assert load_calibration(path) == calibration
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("format_version = 9\n", "unsupported calibration format_version"),
        ("[steering]\naxis = 2\n", "different axes"),
        ("[throttle]\naxis = 2\nrest = 1.0\nfull = 1.0\n", "rest and full readings must differ"),
        ("[steering]\nfull_left = 0.5\n", "opposite sides of centre"),
        ("not toml at all = = \n", "not valid TOML"),
    ],
)
def test_bad_calibration_files(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioFileError, match=match):
        load_calibration(path)


def test_interactive_calibration_finds_the_moved_axes():
    # A wheel with steering on axis 3, throttle on 1 and brake on 5 (not the defaults).
    joystick = FakeJoystick()
    joystick.axes = [0.01, 0.8, 0.0, 0.02, 0.0, -0.9]
    rest = list(joystick.axes)
    poses = {
        "LEFT": {3: -0.95},
        "RIGHT": {3: 0.97},
        "THROTTLE": {1: -0.7},
        "BRAKE": {5: 0.85},
    }
    prompts = []

    def confirm(prompt: str) -> None:
        prompts.append(prompt)
        joystick.axes = list(rest)
        for word, axes in poses.items():
            if word in prompt:
                for axis, value in axes.items():
                    joystick.axes[axis] = value

    calibration = calibrate_joystick(joystick, confirm, "wheel")
    assert len(prompts) == 5
    assert calibration.steering == AxisCalibration(3, 0.02, -0.95, 0.97)
    assert (calibration.throttle.axis, calibration.throttle.rest, calibration.throttle.full) == (1, 0.8, -0.7)
    assert (calibration.brake.axis, calibration.brake.rest, calibration.brake.full) == (5, -0.9, 0.85)
    source = JoystickSource(joystick, calibration)
    joystick.axes = [0.0, -0.7, 0.0, -0.95, 0.0, -0.9]
    value = source.read(context())
    assert (value.steer, value.throttle, value.brake) == pytest.approx((1.0, 1.0, 0.0))


def test_interactive_calibration_rejects_a_device_that_does_not_move():
    with pytest.raises(InvalidInputError, match="no axis moved"):
        calibrate_joystick(FakeJoystick(), lambda _prompt: None)


# Command files ----------------------------------------------------------------------------
def test_scripted_source_holds_each_row(tmp_path):
    path = tmp_path / "commands.csv"
    path.write_text("# a test script\nt_s,steer,throttle,brake\n0,0,0.2,0\n1.5,0.1,0,0\n\n3,0,0,1\n")
    source = ScriptedSource(path)
    values = [source.read(context(t)) for t in (0.0, 1.4, 1.5, 2.9, 3.0, 99.0)]
    assert values == [
        DriverInput(0.0, 0.2, 0.0),
        DriverInput(0.0, 0.2, 0.0),
        DriverInput(0.1, 0.0, 0.0),
        DriverInput(0.1, 0.0, 0.0),
        DriverInput(0.0, 0.0, 1.0),
        DriverInput(0.0, 0.0, 1.0),
    ]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("time,steer,throttle,brake\n0,0,0,0\n", "header must be"),
        ("t_s,steer,throttle,brake\n", "no commands"),
        ("t_s,steer,throttle,brake\n0,0,0,0\n0,0,0,0\n", "row 2: t_s 0 must be finite and after"),
        ("t_s,steer,throttle,brake\n0,2,0,0\n", "row 1: steer must lie in"),
        ("t_s,steer,throttle,brake\n0,0,x,0\n", "row 1"),
        ("t_s,steer,throttle,brake\n0,0,0\n", "3 fields, expected 4"),
    ],
)
def test_bad_command_files(tmp_path, text, match):
    path = tmp_path / "commands.csv"
    path.write_text(text)
    with pytest.raises(ScenarioFileError, match=match):
        ScriptedSource(path)
