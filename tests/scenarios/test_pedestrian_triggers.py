"""The aimed pedestrian trigger: with no reaction, the pedestrian reaches the car's footprint."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from preempt_base import InvalidInputError
from scenarios import Pedestrian, World, study_scenario
from scenarios.objects import PedestrianTrigger
from vehicle import VehicleParams

PARAMS = VehicleParams()


def _spec(trigger: PedestrianTrigger, walking: float = 1.4, aim: float = 0.5, name: str = "van-near-uni"):
    spec = study_scenario(name)
    ped = Pedestrian(hazard_index=0, emergence_probability=1.0, walking_speed_mps=walking,
                     trigger=trigger, aim_fraction=aim)
    return dataclasses.replace(spec, pedestrians=(ped,))


def _drive_straight(spec, speed: float, d_ego: float, dt: float = 0.1):
    """Hold speed and lateral offset; return the pedestrian's d when the front bumper reaches
    its s (linear interpolation between samples), and its emergence time."""
    world = World(spec, seed=0, vehicle_params=PARAMS)
    path = spec.road.reference_path
    ped_s = world.pedestrians[0].s_m
    s = ped_s - 60.0
    previous: tuple[float, float] | None = None
    while True:
        x, y = path.to_cartesian(s, d_ego)
        state = np.array([float(x), float(y), float(path.heading(s)), speed, 0.0])
        front = s + PARAMS.body_front_m
        d_ped = world.pedestrians[0].d_m
        if front >= ped_s:
            assert previous is not None  # the loop starts 60 m short of the pedestrian
            f_prev, d_prev = previous
            w = (ped_s - f_prev) / (front - f_prev)
            return d_prev + w * (d_ped - d_prev), world.pedestrians[0].emerged_at_s
        previous = (front, d_ped)
        world.step(state, dt)
        s += speed * dt


@settings(max_examples=40, deadline=None)
@given(st.floats(3.0, 14.0), st.floats(-0.6, 1.6), st.floats(1.0, 1.8), st.sampled_from([0.25, 0.5, 0.75]))
def test_aimed_pedestrian_reaches_the_footprint_within_0_2_m(speed, d_ego, walking, aim):
    spec = _spec("aimed", walking, aim)
    d_ped, emerged = _drive_straight(spec, speed, d_ego)
    assert emerged is not None
    aim_d = d_ego - PARAMS.half_width_m + aim * PARAMS.width_m  # walking left from a right van
    assert abs(d_ped - aim_d) <= 0.2
    assert d_ego - PARAMS.half_width_m <= d_ped <= d_ego + PARAMS.half_width_m


def test_time_to_arrival_trigger_favours_an_offset_car():
    """The defect the aimed trigger removes: the same tta pedestrian misses a car 1 m further left."""
    spec = _spec("tta")
    centre, _ = _drive_straight(spec, 10.0, 0.0)
    offset, _ = _drive_straight(spec, 10.0, 1.0)
    # the pedestrian is at the same place, so it is 1 m further from the offset car's near side
    assert offset == pytest.approx(centre, abs=1e-9)
    aimed_centre, _ = _drive_straight(_spec("aimed"), 10.0, 0.0)
    aimed_offset, _ = _drive_straight(_spec("aimed"), 10.0, 1.0)
    assert aimed_offset - aimed_centre == pytest.approx(1.0, abs=0.2)


def test_aimed_pedestrian_waits_for_a_stopped_car():
    spec = _spec("aimed")
    world = World(spec, seed=0, vehicle_params=PARAMS)
    path = spec.road.reference_path
    s = world.pedestrians[0].s_m - 30.0
    x, y = path.to_cartesian(s, 0.0)
    for _ in range(50):
        world.step(np.array([float(x), float(y), 0.0, 0.0, 0.0]), 0.1)
    assert not world.pedestrian_emerged


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"trigger": "sometimes"}, "trigger must be one of"),
    ({"aim_fraction": 1.5}, "aim_fraction must lie in"),
])
def test_bad_trigger_settings_raise(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        Pedestrian(**kwargs)
