"""One drive of a simulated driver through a scenario, sampled at 10 Hz."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenarios.spec import ScenarioSpec
from scenarios.world import World
from study.driver import DriverParams, SimulatedDriver
from vehicle import KinematicBicycle, Plant, PlantSettings, VehicleParams

__all__ = ["EpisodeRecord", "drive_episode"]

SAMPLE_RATE_HZ = 10.0


@dataclass(frozen=True)
class EpisodeRecord:
    """What one drive produced: the ego's samples, the pedestrian's, and the outcome."""

    t_s: np.ndarray
    """Sample times [s], shape (T,)."""
    states: np.ndarray
    """Ego Cartesian states (x, y, heading, speed, steer) at the samples, shape (T, 5)."""
    s_m: np.ndarray
    """Ego arc length along the road [m], shape (T,)."""
    d_m: np.ndarray
    """Ego lateral offset [m], shape (T,)."""
    pedestrian_xy_m: np.ndarray
    """First pedestrian's world position, shape (T, 2); NaN when the scenario has none."""
    pedestrian_walking: np.ndarray
    """Whether the first pedestrian walks at each sample, shape (T,)."""
    pedestrian_visible: np.ndarray
    """Whether the driver sees the first pedestrian at each sample, shape (T,)."""
    collision: str | None
    """What the ego hit, or ``None``."""
    pedestrian_emerged: bool
    """Whether a pedestrian walked out during the drive."""
    left_road: bool
    """Whether the body left the road (counted as a ``"road_boundary"`` collision too)."""


def drive_episode(
    spec: ScenarioSpec,
    driver_params: DriverParams,
    seed: int,
    vehicle_params: VehicleParams | None = None,
    substeps: int = 2,
) -> EpisodeRecord:
    """Drive ``spec`` once with a simulated driver; the seed fixes the pedestrian draw and noise.

    The drive ends when the rear axle passes ``spec.end_s_m``, at the first collision, or after
    ``spec.max_duration_s``.

    Parameters
    ----------
    spec
        The scenario to drive.
    driver_params
        The simulated driver.
    seed
        Seed of the pedestrian draw and the driver's noise.
    vehicle_params
        The ego vehicle; the default one when None.
    substeps
        Plant steps per control period.
    """
    vehicle_params = vehicle_params if vehicle_params is not None else VehicleParams()
    seeds = np.random.SeedSequence(seed).spawn(2)
    world = World(spec, seed=int(seeds[0].generate_state(1)[0]), vehicle_params=vehicle_params)
    driver = SimulatedDriver(driver_params, spec, np.random.default_rng(seeds[1]), vehicle_params)
    path = spec.road.reference_path
    x0, y0 = path.to_cartesian(spec.ego_start_s_m, spec.ego_start_d_m)
    state = np.array(
        [float(x0), float(y0), float(path.heading(spec.ego_start_s_m)), spec.ego_start_speed_mps, 0.0]
    )
    dt = 1.0 / SAMPLE_RATE_HZ
    plant = Plant(KinematicBicycle(vehicle_params), state, PlantSettings(dt_s=dt, substeps=substeps))
    n_max = int(spec.max_duration_s * SAMPLE_RATE_HZ) + 1
    has_ped = bool(spec.pedestrians)
    states, s_list, d_list, ped_xy, ped_walk, ped_vis = [], [], [], [], [], []
    collision: str | None = None
    for k in range(n_max):
        s, d = path.to_frenet(state[0], state[1])
        visible = world.visible_objects(state)
        states.append(state.copy())
        s_list.append(float(s))
        d_list.append(float(d))
        if has_ped:
            ped_xy.append(world.pedestrian_xy(0))
            ped_walk.append(world.pedestrians[0].walking)
            ped_vis.append(any(o.kind == "pedestrian" and o.index == 0 for o in visible))
        collision = world.collision(state, vehicle_params)
        if collision is not None or float(s) >= spec.end_s_m:
            break
        command = driver.act(state, visible, k * dt)
        world.step(state, dt)
        state = plant.step(command)
    n = len(states)
    return EpisodeRecord(
        t_s=dt * np.arange(n),
        states=np.asarray(states),
        s_m=np.asarray(s_list),
        d_m=np.asarray(d_list),
        pedestrian_xy_m=np.asarray(ped_xy) if has_ped else np.full((n, 2), np.nan),
        pedestrian_walking=np.asarray(ped_walk, dtype=bool) if has_ped else np.zeros(n, bool),
        pedestrian_visible=np.asarray(ped_vis, dtype=bool) if has_ped else np.zeros(n, bool),
        collision=collision,
        pedestrian_emerged=world.pedestrian_emerged,
        left_road=collision == "road_boundary",
    )
