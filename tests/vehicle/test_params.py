"""Vehicle parameters: presets and validation."""

from __future__ import annotations

import math

import pytest

from preempt_base import InvalidInputError, PlannerError
from vehicle import VehicleParams


@pytest.mark.parametrize("name", ["midsize-sedan", "ford-escort", "bmw-320i", "vw-vanagon"])
def test_presets_are_valid_and_consistent(name):
    p = VehicleParams.preset(name)
    assert p.name == name
    assert p.wheelbase_m == pytest.approx(p.lf_m + p.lr_m)
    assert 0 < p.max_steer_rad < math.pi / 2
    assert p.body_front_m > p.wheelbase_m


def test_commonroad_geometry_facts():
    # Axle distances published in feet with the CommonRoad vehicle models.
    assert VehicleParams.bmw_320i().wheelbase_m == pytest.approx(2.5789, abs=1e-4)
    assert VehicleParams.ford_escort().wheelbase_m == pytest.approx(2.3927, abs=1e-4)
    assert VehicleParams.vw_vanagon().wheelbase_m == pytest.approx(2.4719, abs=1e-4)
    assert VehicleParams.vw_vanagon().width_m == 1.844


def test_unknown_preset():
    with pytest.raises(InvalidInputError, match=r"unknown vehicle preset 'tesla'; choose one of"):
        VehicleParams.preset("tesla")


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"lf_m": -1.0}, r"lf_m must lie in \(0, 10\] m, got -1 m"),
        ({"max_steer_rad": math.pi / 2}, r"max_steer_rad must lie in \(0, 1.5708\) rad"),
        ({"max_steer_rad": 2.0}, r"max_steer_rad must lie in"),
        ({"width_m": float("nan")}, r"width_m must be a finite number"),
        ({"max_decel_mps2": 9.0}, r"max_emergency_decel_mps2 must be >= max_decel_mps2"),
        ({"length_m": 2.0}, r"length_m must cover the rear overhang and the wheelbase"),
    ],
)
def test_bad_fields_name_the_field_and_range(fields, message):
    with pytest.raises(InvalidInputError, match=message):
        VehicleParams(**fields)


def test_negative_wheelbase_is_rejected():
    with pytest.raises(InvalidInputError, match=r"wheelbase_m must lie in \(0, 20\] m, got -2.5 m"):
        VehicleParams.from_wheelbase(-2.5)
    p = VehicleParams.from_wheelbase(2.7, lr_fraction=0.5)
    assert p.lf_m == p.lr_m == pytest.approx(1.35)


def test_errors_share_the_project_base():
    with pytest.raises(PlannerError):
        VehicleParams(lr_m=0.0)
    with pytest.raises(ValueError):
        VehicleParams(lr_m=0.0)


def test_params_are_frozen():
    p = VehicleParams()
    with pytest.raises(AttributeError):
        p.lf_m = 2.0  # type: ignore[misc]
