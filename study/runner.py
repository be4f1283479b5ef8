"""The study protocol: each simulated driver does a pilot run, then drives the 8 scenarios.

Protocol (after the paper): one pilot run per driver to get used to the car (driven but not
recorded), then the 8 study scenarios in a per-driver random order; in every run the
pedestrian behind the hazard walks out with probability 0.3. Every random choice derives from
one seed, so ``run_study(..., seed=N)`` is reproducible.

Optionally (:attr:`StudyProtocol.parked_row_variations`) every driver then also drives rows of
parked cars of the ``parked-row`` family (:func:`scenarios.families.parked_row`), recorded like
the others, with the pedestrian stepping out of one of the row's gaps with the same
probability. They come after the 8 scenes from a random stream of their own, so the 8 scenes'
runs are the same with or without them, and the analysis keeps them out of Table 1.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios.families import parked_row
from scenarios.spec import STUDY_SCENARIO_NAMES, ScenarioSpec, study_scenario
from study.demonstrations import Run, write_demonstrations
from study.driver import DriverParams
from study.episode import EpisodeRecord, drive_episode
from study.population import (
    PopulationConfig,
    default_population_config,
    draw_population,
    load_population_config,
)
from vehicle import VehicleParams

__all__ = ["SIMULATED_NOTE", "StudyProtocol", "StudyResult", "run_from_record", "run_study", "simulate_runs"]

SIMULATED_NOTE = "Simulated drivers calibrated to the paper's published Table 1, not recorded people."


@dataclass(frozen=True)
class StudyProtocol:
    """How the study is run."""

    scenario_names: tuple[str, ...] = STUDY_SCENARIO_NAMES
    """Scenarios every driver drives once (recorded)."""
    pilot_scenario: str = "van-far-uni"
    """Scenario of the unrecorded pilot run."""
    pilot_emergence_probability: float = 1.0
    """In the pilot a pedestrian always walks out, to prime the driver (as in the paper)."""
    emergence_probability: float = 0.3
    """Probability that the pedestrian walks out in a recorded run (the paper's 30 %)."""
    shuffle_order: bool = True
    """Drive the scenarios in a per-driver random order."""
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    """The car every driver drives."""
    parked_row_variations: tuple[int, ...] = ()
    """Variations of the ``parked-row`` family every driver also drives, recorded, after the 8
    scenes (none in the paper's study)."""

    def __post_init__(self) -> None:
        for name in (*self.scenario_names, self.pilot_scenario):
            if name not in STUDY_SCENARIO_NAMES:
                raise InvalidInputError(
                    f"unknown study scenario {name!r}; choose from {list(STUDY_SCENARIO_NAMES)}"
                )
        require_range("emergence_probability", self.emergence_probability, 0.0, 1.0, low_inclusive=True)
        require_range(
            "pilot_emergence_probability", self.pilot_emergence_probability, 0.0, 1.0, low_inclusive=True
        )
        variations = self.parked_row_variations
        if not isinstance(variations, tuple) or any(
            isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in variations
        ):
            raise InvalidInputError(
                f"parked_row_variations must be a tuple of non-negative integers, got {variations!r}"
            )
        if len(set(variations)) != len(variations):
            raise InvalidInputError(f"parked_row_variations has repeats: {variations!r}")

    def row_scenarios(self) -> dict[str, ScenarioSpec]:
        """The parked-row scenes of the protocol by name, with its emergence probability.

        Returns
        -------
        dict
            Scenario name (``parked-row-N``) -> spec, in the order of the variations.
        """
        out = {}
        for variation in self.parked_row_variations:
            spec = parked_row(variation)
            peds = tuple(dataclasses.replace(p, emergence_probability=self.emergence_probability)
                         for p in spec.pedestrians)
            out[spec.name] = dataclasses.replace(spec, pedestrians=peds)
        return out

    def to_dict(self) -> dict:
        """For the manifest."""
        return {
            "scenario_names": list(self.scenario_names),
            "pilot_scenario": self.pilot_scenario,
            "pilot_recorded": False,
            "pilot_emergence_probability": self.pilot_emergence_probability,
            "emergence_probability": self.emergence_probability,
            "shuffle_order": self.shuffle_order,
            "sample_rate_hz": 10.0,
            "vehicle": self.vehicle.name,
            **({"parked_row_variations": list(self.parked_row_variations)}
               if self.parked_row_variations else {}),
        }


@dataclass(frozen=True)
class StudyResult:
    """What a study run produced."""

    runs: tuple[Run, ...]
    """The recorded runs."""
    drivers: tuple[DriverParams, ...]
    """The drivers' parameters."""
    path: Path | None
    """Dataset directory, if written."""
    pilot_collisions: int
    """Pilot runs that ended in a collision (not recorded)."""

    def drivers_hitting_pedestrian(self) -> int:
        """How many drivers hit the pedestrian in at least one recorded run."""
        return len({r.driver_id for r in self.runs if r.collision == "pedestrian"})


def run_from_record(run_id: int, driver_id: int, spec: ScenarioSpec, record: EpisodeRecord) -> Run:
    """One study run (the dataset's unit) from a driven episode of a study scenario.

    Shared by the simulated study and the recorder, so a recorded person's run and a simulated
    driver's have the same fields: the first hazard, its centre in the world frame, the ego
    lane's edges, the trajectory and the pedestrian's.

    Parameters
    ----------
    run_id
        Number of the run in its dataset.
    driver_id
        The driver (simulated or recorded participant).
    spec
        The scenario driven (it has at least one hazard).
    record
        What happened in the episode.
    """
    if not spec.hazards:
        raise InvalidInputError(f"scenario {spec.name!r} has no hazard; a study run is about one")
    hazard = spec.hazards[0]
    hx, hy = spec.road.reference_path.to_cartesian(hazard.s_m, hazard.d_m)
    st = record.states
    walking = record.pedestrian_walking.astype(float) if spec.pedestrians else np.full(len(st), np.nan)
    return Run(
        run_id=run_id,
        driver_id=driver_id,
        scenario=spec.name,
        road_type=spec.traffic,
        good=record.collision is None,
        collision=record.collision,
        pedestrian_emerged=record.pedestrian_emerged,
        hazard=hazard,
        hazard_xy_m=(float(hx), float(hy)),
        lane_right_m=spec.road.right_edge_d_m,
        lane_left_m=spec.road.own_lane_left_d_m,
        t_s=record.t_s,
        x_m=st[:, 0],
        y_m=st[:, 1],
        heading_rad=st[:, 2],
        speed_mps=st[:, 3],
        s_m=record.s_m,
        d_m=record.d_m,
        ped_x_m=record.pedestrian_xy_m[:, 0],
        ped_y_m=record.pedestrian_xy_m[:, 1],
        ped_walking=walking,
    )


def simulate_runs(
    drivers: Sequence[DriverParams], seed: int, protocol: StudyProtocol | None = None, progress: bool = False
) -> StudyResult:
    """Drive every driver through the protocol in memory (nothing is written).

    Parameters
    ----------
    drivers
        The drivers.
    seed
        Seed of every run.
    protocol
        Scenarios, repetitions and order; the paper's when None.
    progress
        Show a progress bar on stderr.
    """
    protocol = protocol if protocol is not None else StudyProtocol()
    specs = {name: study_scenario(name, protocol.emergence_probability) for name in protocol.scenario_names}
    pilot = study_scenario(protocol.pilot_scenario, protocol.pilot_emergence_probability)
    rows = protocol.row_scenarios()
    runs: list[Run] = []
    pilot_collisions = 0
    per_driver = np.random.SeedSequence([int(seed), 2]).spawn(len(drivers))
    # A stream of its own, so the 8 scenes' runs do not depend on whether rows are driven.
    row_seeds = np.random.SeedSequence([int(seed), 3]).generate_state(max(len(drivers) * len(rows), 1))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(drivers) * (len(specs) + len(rows) + 1), desc="study", unit="run")
    for driver_id, (params, child) in enumerate(zip(drivers, per_driver, strict=True)):
        rng = np.random.default_rng(child)
        order = list(protocol.scenario_names)
        if protocol.shuffle_order:
            rng.shuffle(order)
        run_seeds = rng.integers(0, 2**31 - 1, size=len(order) + 1)
        pilot_record = drive_episode(pilot, params, int(run_seeds[0]), protocol.vehicle)
        pilot_collisions += pilot_record.collision is not None
        if bar is not None:
            bar.update()
        for name, run_seed in zip(order, run_seeds[1:], strict=True):
            record = drive_episode(specs[name], params, int(run_seed), protocol.vehicle)
            runs.append(run_from_record(len(runs), driver_id, specs[name], record))
            if bar is not None:
                bar.update()
        for k, spec in enumerate(rows.values()):
            record = drive_episode(spec, params, int(row_seeds[driver_id * len(rows) + k]), protocol.vehicle)
            runs.append(run_from_record(len(runs), driver_id, spec, record))
            if bar is not None:
                bar.update()
    if bar is not None:
        bar.close()
    return StudyResult(tuple(runs), tuple(drivers), None, pilot_collisions)


def run_study(
    out_dir: str | os.PathLike | None,
    n_drivers: int = 24,
    seed: int = 0,
    config: PopulationConfig | str | os.PathLike | None = None,
    protocol: StudyProtocol | None = None,
    progress: bool = False,
    overwrite: bool = False,
) -> StudyResult:
    """Draw a population, run the protocol and (if ``out_dir``) write the dataset atomically.

    Parameters
    ----------
    out_dir
        Dataset directory, or ``None`` to keep the runs in memory only.
    n_drivers
        Size of the population (the paper's 24).
    seed
        Seed of the population draw and of every run.
    config
        A :class:`PopulationConfig`, a path to a population TOML, or ``None`` for the default.
    protocol
        Scenarios, repetitions and order; the paper's when None.
    progress
        Show a progress bar on stderr.
    overwrite
        Replace ``out_dir`` if it exists (as a whole, atomically).
    """
    if config is None:
        config = default_population_config()
    elif not isinstance(config, PopulationConfig):
        config = load_population_config(config)
    protocol = protocol if protocol is not None else StudyProtocol()
    drivers = draw_population(config, n_drivers, seed)
    result = simulate_runs(drivers, seed, protocol, progress)
    if out_dir is None:
        return result
    scenarios = {
        name: study_scenario(name, protocol.emergence_probability).to_dict()
        for name in protocol.scenario_names
    }
    scenarios.update({name: spec.to_dict() for name, spec in protocol.row_scenarios().items()})
    population = {
        "config": config.to_dict(),
        "n_drivers": n_drivers,
        "seed": seed,
        "drivers": [
            {"driver_id": i, **{k: getattr(d, k) for k in DriverParams.field_names()}}
            for i, d in enumerate(drivers)
        ],
        "pilot_collisions": result.pilot_collisions,
    }
    path = write_demonstrations(
        result.runs,
        out_dir,
        scenarios=scenarios,
        source="simulated",
        note=SIMULATED_NOTE,
        protocol=protocol.to_dict(),
        population=population,
        overwrite=overwrite,
    )
    return StudyResult(result.runs, result.drivers, path, result.pilot_collisions)
