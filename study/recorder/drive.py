"""One run of the simulator.

The scenario's world, the project's plant and the crowd, stepped once per control period from a
:class:`DriverInput` (no window needed).

The order of one control period is that of :func:`study.drive_episode`: observe (sample,
visibility, collision, end of the run), read the driver, advance the world, advance the plant.
A simulated driver put at the wheel through :class:`SimulatedDriverSource` therefore drives
exactly the trajectory :func:`drive_episode` gives it, which the tests check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from preempt_base import InvalidInputError
from scenarios.spec import ScenarioSpec
from scenarios.world import ObservedObject, World, ego_footprint
from study.episode import EpisodeRecord
from study.recorder.crowd import Crowd, CrowdSettings
from study.recorder.inputs import ControlContext, ControlMapping, DriverInput
from vehicle import KinematicBicycle, Plant, PlantSettings, VehicleParams

__all__ = ["Drive", "DriveSettings", "world_seed"]


def world_seed(run_seed: int) -> int:
    """Seed of the :class:`World` of a run, derived as :func:`drive_episode` derives it.

    Parameters
    ----------
    run_seed
        The run's seed.
    """
    return int(np.random.SeedSequence(int(run_seed)).spawn(2)[0].generate_state(1)[0])


@dataclass(frozen=True)
class DriveSettings:
    """The car and how it is driven (shared by every run of a session)."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    """The car (the study protocol's)."""
    plant: PlantSettings = field(default_factory=lambda: PlantSettings(dt_s=0.1, substeps=2))
    """Control period, integration, steering lag and input delay (the study's: 10 Hz, 2 RK4
    sub-steps, no lag)."""
    mapping: ControlMapping = field(default_factory=ControlMapping)
    """Pedals and wheel to command."""

    def __post_init__(self) -> None:
        if not isinstance(self.vehicle, VehicleParams):
            raise InvalidInputError(f"vehicle must be VehicleParams, got {type(self.vehicle).__name__}")
        if not isinstance(self.plant, PlantSettings):
            raise InvalidInputError(f"plant must be PlantSettings, got {type(self.plant).__name__}")
        if abs(self.plant.dt_s - 0.1) > 1e-12:
            raise InvalidInputError(
                "the demonstration schema samples at 10 Hz; plant.dt_s must be 0.1 s, "
                f"got {self.plant.dt_s:g}"
            )

    def to_dict(self) -> dict:
        """For the manifest."""
        return {
            "control_period_s": self.plant.dt_s,
            "substeps": self.plant.substeps,
            "steering_lag_s": self.plant.steering_lag_s,
            "input_delay_s": self.plant.input_delay_s,
            "coast_decel_mps2": self.mapping.coast_decel_mps2,
            "vehicle": self.vehicle.name,
        }


class Drive:
    """The state of one run.

    Parameters
    ----------
    spec
        The scenario.
    run_seed
        Seed of the run (the pedestrian's draw, as :func:`drive_episode` uses it).
    settings
        Car, plant and pedal map.
    crowd_settings
        People on the pathways, or ``None`` for an empty street.
    crowd_seed
        Fixes the crowd.
    """

    def __init__(
        self,
        spec: ScenarioSpec,
        run_seed: int,
        settings: DriveSettings | None = None,
        crowd_settings: CrowdSettings | None = None,
        crowd_seed: int = 0,
    ) -> None:
        self.spec = spec
        self.settings = settings if settings is not None else DriveSettings()
        vehicle = self.settings.vehicle
        self.world = World(spec, seed=world_seed(run_seed), vehicle_params=vehicle)
        self.crowd = (
            Crowd(spec.road, (spec.ego_start_s_m - 30.0, spec.end_s_m + 80.0), crowd_seed, crowd_settings)
            if crowd_settings is not None
            else None
        )
        path = spec.road.reference_path
        x0, y0 = path.to_cartesian(spec.ego_start_s_m, spec.ego_start_d_m)
        state = np.array(
            [float(x0), float(y0), float(path.heading(spec.ego_start_s_m)), spec.ego_start_speed_mps, 0.0]
        )
        self.plant = Plant(KinematicBicycle(vehicle), state, self.settings.plant)
        self.dt_s = self.settings.plant.dt_s
        self.n_max = int(spec.max_duration_s / self.dt_s) + 1
        self.state = self.plant.state.copy()
        self.previous_state = self.state.copy()
        self.commanded_steer_rad = float(self.state[4])
        self.last_input = DriverInput()
        self.collision: str | None = None
        self.finished = False
        self.visible: tuple[ObservedObject, ...] = ()
        self._states: list[np.ndarray] = []
        self._s: list[float] = []
        self._d: list[float] = []
        self._ped_xy: list[tuple[float, float]] = []
        self._ped_walk: list[bool] = []
        self._ped_vis: list[bool] = []
        self._observe()

    @property
    def t_s(self) -> float:
        """Time of the latest sample since the run's start [s]."""
        return (len(self._states) - 1) * self.dt_s

    @property
    def s_m(self) -> float:
        """Arc length of the latest sample [m]."""
        return self._s[-1]

    def context(self) -> ControlContext:
        """What an input source may look at for the next command."""
        return ControlContext(
            self.t_s,
            self.dt_s,
            self.state.copy(),
            self.visible,
            self.commanded_steer_rad,
            self.settings.vehicle,
            self.settings.mapping,
        )

    def _observe(self) -> None:
        world, state = self.world, self.state
        s, d = world.road.reference_path.to_frenet(state[0], state[1])
        self.visible = tuple(world.visible_objects(state))
        self._states.append(state.copy())
        self._s.append(float(s))
        self._d.append(float(d))
        if self.spec.pedestrians:
            self._ped_xy.append(world.pedestrian_xy(0))
            self._ped_walk.append(world.pedestrians[0].walking)
            self._ped_vis.append(any(o.kind == "pedestrian" and o.index == 0 for o in self.visible))
        collision = world.collision(state, self.settings.vehicle)
        if (
            collision is None
            and self.crowd is not None
            and self.crowd.settings.crossers
            and self.crowd.collision(ego_footprint(state, self.settings.vehicle))
        ):
            collision = "pedestrian"
        self.collision = collision
        if collision is not None or float(s) >= self.spec.end_s_m or len(self._states) >= self.n_max:
            self.finished = True

    def step(self, driver_input: DriverInput) -> bool:
        """One control period with ``driver_input``; returns whether the run is over.

        Parameters
        ----------
        driver_input
            Pedals and wheel for this control period.
        """
        if self.finished:
            raise InvalidInputError("the run is over; start a new Drive")
        st = self.settings
        command = st.mapping.command(driver_input, self.commanded_steer_rad, st.vehicle, self.dt_s)
        applied = self.plant.saturate(command)
        limit = st.vehicle.max_steer_rad
        # The plant integrates the saturated rate into its commanded wheel angle; track it.
        self.commanded_steer_rad = min(max(self.commanded_steer_rad + applied[1] * self.dt_s, -limit), limit)
        self.last_input = driver_input
        self.world.step(self.state, self.dt_s)
        if self.crowd is not None:
            self.crowd.step(self.dt_s, self.s_m, st.vehicle.body_front_m, float(self.state[3]))
        self.previous_state = self.state
        self.state = self.plant.step(command)
        self._observe()
        return self.finished

    def pose(self, alpha: float) -> np.ndarray:
        """The ego state a fraction ``alpha`` of the way from the previous sample to the latest.

        (rendering runs faster than the control period; interpolating keeps motion smooth).

        Parameters
        ----------
        alpha
            Fraction of the control period, in [0, 1].
        """
        a = min(max(float(alpha), 0.0), 1.0)
        prev, cur = self.previous_state, self.state
        out = prev + a * (cur - prev)
        out[2] = prev[2] + a * math.remainder(cur[2] - prev[2], 2 * math.pi)
        return out

    def record(self) -> EpisodeRecord:
        """The run's samples in the form :func:`drive_episode` returns them."""
        n = len(self._states)
        has_ped = bool(self.spec.pedestrians)
        return EpisodeRecord(
            t_s=self.dt_s * np.arange(n),
            states=np.asarray(self._states),
            s_m=np.asarray(self._s),
            d_m=np.asarray(self._d),
            pedestrian_xy_m=np.asarray(self._ped_xy) if has_ped else np.full((n, 2), np.nan),
            pedestrian_walking=np.asarray(self._ped_walk, dtype=bool) if has_ped else np.zeros(n, bool),
            pedestrian_visible=np.asarray(self._ped_vis, dtype=bool) if has_ped else np.zeros(n, bool),
            collision=self.collision,
            pedestrian_emerged=self.world.pedestrian_emerged,
            left_road=self.collision == "road_boundary",
        )
