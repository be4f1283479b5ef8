"""Plant simulation: the kinematic bicycle behind saturating, optionally lagged actuators.

This is the closed loop's "real car". The controller commands an acceleration and a steering
rate; the plant

1. delays the command by ``input_delay_s`` (a FIFO of whole control periods),
2. saturates acceleration to ``[-max_emergency_decel, max_accel]`` and the steering rate to
   ``+/- max_steer_rate``,
3. integrates the commanded steering angle and, with ``steering_lag_s > 0``, lets the real
   wheel angle follow it as a first-order lag (itself rate-limited),
4. keeps the steering angle within ``+/- max_steer`` and the speed within
   ``[0, max_speed]`` (the car neither reverses nor exceeds its top speed),
5. integrates the model with RK4 over ``substeps`` sub-steps per control period.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from preempt_base.errors import InvalidInputError
from preempt_base.validation import require_finite_array, require_range
from vehicle.bicycle import Curvature, KinematicBicycle

__all__ = ["Plant", "PlantSettings", "SimulationResult", "simulate"]


@dataclass(frozen=True)
class PlantSettings:
    """How the plant turns commands into motion."""

    dt_s: float = 0.1
    """Control period: how long each command is held [s]."""
    substeps: int = 4
    """RK4 sub-steps per control period."""
    steering_lag_s: float = 0.0
    """Time constant of the first-order lag from commanded to real steering angle [s]; 0 = none."""
    input_delay_s: float = 0.0
    """Dead time before a command takes effect [s], rounded to whole control periods."""

    def __post_init__(self) -> None:
        require_range("dt_s", self.dt_s, 0.0, 10.0, unit="s")
        require_range("steering_lag_s", self.steering_lag_s, 0.0, 5.0, low_inclusive=True,
                      unit="s")
        require_range("input_delay_s", self.input_delay_s, 0.0, 5.0, low_inclusive=True, unit="s")
        if not isinstance(self.substeps, int) or not 1 <= self.substeps <= 1000:
            raise InvalidInputError(f"substeps must be an integer in [1, 1000], got {self.substeps!r}")

    @property
    def delay_steps(self) -> int:
        """Input delay in whole control periods."""
        return round(self.input_delay_s / self.dt_s)


@dataclass(frozen=True)
class SimulationResult:
    """A plant rollout."""

    times_s: np.ndarray
    """Sample times, shape (T+1,) [s]."""
    states: np.ndarray
    """States at the sample times, shape (T+1, 5), in the model's frame."""
    applied_inputs: np.ndarray
    """Inputs after delay and saturation, shape (T, 2): acceleration [m/s^2], steering rate [rad/s]."""


class Plant:
    """A stateful plant: call :meth:`step` once per control period.

    Parameters
    ----------
    model
        The kinematic bicycle (either frame) whose parameters give the actuator limits.
    initial_state
        State at time zero, shape (5,).
    settings
        Sampling, lag and delay.
    curvature
        Path curvature (number or ``kappa(s)``) for a Frenet model; ignored for Cartesian.
    """

    def __init__(
        self,
        model: KinematicBicycle,
        initial_state: np.ndarray,
        settings: PlantSettings | None = None,
        curvature: Curvature = 0.0,
    ) -> None:
        self.model = model
        self.settings = settings if settings is not None else PlantSettings()
        self.curvature = curvature
        self.state = require_finite_array("initial_state", initial_state, (5,)).copy()
        self._clip_state(self.state)
        self.time_s = 0.0
        self._commanded_steer = float(self.state[4])
        self._queue: deque[np.ndarray] = deque(
            [np.zeros(2)] * self.settings.delay_steps, maxlen=self.settings.delay_steps + 1
        )

    def _clip_state(self, x: np.ndarray) -> None:
        p = self.model.params
        x[4] = min(max(x[4], -p.max_steer_rad), p.max_steer_rad)
        x[3] = min(max(x[3], 0.0), p.max_speed_mps)

    def saturate(self, command: np.ndarray) -> np.ndarray:
        """Clip a command (acceleration, steering rate) to the actuator limits.

        Parameters
        ----------
        command
            Commanded (acceleration [m/s^2], steering rate [rad/s]), shape (2,).
        """
        p = self.model.params
        accel = min(max(float(command[0]), -p.max_emergency_decel_mps2), p.max_accel_mps2)
        rate = min(max(float(command[1]), -p.max_steer_rate_radps), p.max_steer_rate_radps)
        return np.array([accel, rate])

    def step(self, command: Sequence[float] | np.ndarray) -> np.ndarray:
        """Apply one command for one control period; return the new state (a copy).

        Parameters
        ----------
        command
            Commanded (acceleration [m/s^2], steering rate [rad/s]), shape (2,); saturated,
            lagged and delayed as the plant's settings say.
        """
        command = require_finite_array("command", command, (2,))
        self._queue.append(command.copy())
        applied = self.saturate(self._queue.popleft())
        self.last_applied = applied
        st = self.settings
        p = self.model.params
        h = st.dt_s / st.substeps
        x = self.state
        for _ in range(st.substeps):
            # The commanded wheel angle integrates the commanded rate within the angle limit.
            self._commanded_steer = min(max(self._commanded_steer + applied[1] * h,
                                            -p.max_steer_rad), p.max_steer_rad)
            if st.steering_lag_s > 0.0:
                rate = (self._commanded_steer - x[4]) / st.steering_lag_s
            else:
                rate = (self._commanded_steer - x[4]) / h
            rate = min(max(rate, -p.max_steer_rate_radps), p.max_steer_rate_radps)
            accel = applied[0]
            if accel < 0.0 and x[3] + accel * h < 0.0:
                # No reversing: integrate exactly up to the stopping time, then stand still.
                t_stop = x[3] / -accel
                if t_stop > 0.0:
                    x = self.model.integrate(x, np.array([accel, rate]), t_stop, self.curvature)
                x[3] = 0.0
                x[4] = x[4] + rate * (h - t_stop)
            else:
                x = self.model.integrate(x, np.array([accel, rate]), h, self.curvature)
            self._clip_state(x)
        self.state = x
        self.time_s += st.dt_s
        return x.copy()


def simulate(
    model: KinematicBicycle,
    initial_state: np.ndarray,
    commands: np.ndarray,
    settings: PlantSettings | None = None,
    curvature: Curvature = 0.0,
) -> SimulationResult:
    """Roll the plant out under a sequence of commands, shape (T, 2).

    Returns the states after every control period, starting with ``initial_state``.

    Parameters
    ----------
    model
        The kinematic bicycle to roll out (its frame is the states').
    initial_state
        State at time zero, shape (5,).
    commands
        One command (acceleration [m/s^2], steering rate [rad/s]) per control period, shape (T, 2).
    settings
        The plant's control period, lag, delay and saturation; the defaults when None.
    curvature
        Path curvature [1/m]; a number, or a callable ``kappa(s)`` evaluated at every stage
        (road-frame form only; the Cartesian form ignores it).
    """
    commands = require_finite_array("commands", commands)
    if commands.ndim != 2 or commands.shape[1] != 2:
        raise InvalidInputError(f"commands must have shape (T, 2), got {commands.shape}")
    plant = Plant(model, initial_state, settings, curvature)
    states = [plant.state.copy()]
    applied = []
    for command in commands:
        states.append(plant.step(command))
        applied.append(plant.last_applied)
    dt = plant.settings.dt_s
    return SimulationResult(
        times_s=dt * np.arange(len(states)),
        states=np.asarray(states),
        applied_inputs=np.asarray(applied).reshape(-1, 2),
    )
