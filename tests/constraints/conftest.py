"""Synthetic demonstrations for the learned-envelope tests.

Each synthetic driver passes one parked hazard: cruising in the lane centre, moving left by an
amount of its own from its own D_thresh on, slowing down while passing, and (on two-way roads)
returning to the lane centre after the hazard. Samples are taken at 10 Hz like the study's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from scenarios import Hazard


@dataclass(frozen=True)
class SyntheticRun:
    """The fields of a study run the training reads."""

    run_id: str
    driver_id: str
    scenario: str
    road_type: str
    hazard: Hazard
    s_m: np.ndarray
    d_m: np.ndarray
    speed_mps: np.ndarray
    good: bool = True


def smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def synthetic_run(
    hazard: Hazard,
    road_type: str,
    driver: str,
    rng: np.random.Generator,
    scenario: str = "van-near-uni",
    shift_m: float = 1.2,
    d_thresh_m: float = 30.0,
    cruise_mps: float = 10.0,
    slow_mps: float = 2.0,
    start_s_m: float = 0.0,
    end_s_m: float = 200.0,
) -> SyntheticRun:
    """One demonstration with per-driver randomised shift, onset and speeds."""
    shift = shift_m + rng.normal(0.0, 0.15)
    onset = d_thresh_m + rng.normal(0.0, 3.0)
    cruise = cruise_mps + rng.normal(0.0, 0.4)
    slow = slow_mps + rng.normal(0.0, 0.3)
    sign = 1.0 if hazard.side == "right" else -1.0
    ramp = 15.0
    after = hazard.s_m + 0.5 * hazard.length_m + 3.0

    def lateral(s: np.ndarray) -> np.ndarray:
        up = smoothstep((s - (hazard.s_m - onset)) / ramp)
        down = smoothstep((s - after) / ramp) if road_type == "bi" else 0.0
        return sign * shift * (up - down)

    def speed(s: np.ndarray) -> np.ndarray:
        dip = smoothstep((s - (hazard.s_m - onset)) / 20.0) - smoothstep((s - after) / 20.0)
        return cruise - slow * dip

    s = [start_s_m]
    while s[-1] < end_s_m:
        s.append(s[-1] + 0.1 * float(speed(np.array(s[-1]))))
    s_arr = np.array(s)
    return SyntheticRun(
        f"{driver}-{scenario}-{rng.integers(1_000_000)}",
        driver,
        scenario,
        road_type,
        hazard,
        s_arr,
        lateral(s_arr),
        speed(s_arr),
    )


def synthetic_study(n_drivers: int = 6, seed: int = 0, runs_per_driver: int = 2) -> list[SyntheticRun]:
    """Two scenarios (a near van on a one-way road, a far truck on a two-way road)."""
    rng = np.random.default_rng(seed)
    van = Hazard(s_m=100.0, d_m=-2.55, length_m=5.2, width_m=2.0, kind="van", closeness="near")
    truck = Hazard(s_m=100.0, d_m=-3.3, length_m=9.0, width_m=2.5, kind="truck", closeness="far")
    runs = []
    for index in range(n_drivers):
        driver = f"d{index:02d}"
        for _ in range(runs_per_driver):
            runs.append(synthetic_run(van, "uni", driver, rng, "van-near-uni", shift_m=1.4, d_thresh_m=35.0))
            runs.append(
                synthetic_run(
                    truck, "bi", driver, rng, "truck-far-bi", shift_m=0.6, d_thresh_m=15.0, slow_mps=1.0
                )
            )
    return runs


@pytest.fixture(scope="session")
def study_runs() -> list[SyntheticRun]:
    return synthetic_study()


@pytest.fixture(scope="session")
def trained(study_runs):
    from constraints import train_models

    return train_models(study_runs)
