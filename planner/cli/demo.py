"""`preempt demo`: run the pipeline on the embedded defaults and say what was done."""

from __future__ import annotations

import argparse

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = sub.add_parser("demo", help="run the whole pipeline on the embedded defaults")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from vehicle import KinematicBicycle, PlantSettings, VehicleParams, simulate

    params = VehicleParams.midsize_sedan()
    model = KinematicBicycle(params)
    commands = np.tile([0.0, 0.05], (50, 1))
    result = simulate(model, np.array([0.0, 0.0, 0.0, 10.0, 0.0]), commands,
                      PlantSettings(dt_s=0.1))
    x, y, heading, _speed, steer = result.states[-1]
    print("preempt demo: only the vehicle tier is available in this version.")
    print(f"Simulated {len(commands)} steps of 0.1 s of a {params.name} at 10 m/s steering "
          f"at 0.05 rad/s: final position ({x:.2f}, {y:.2f}) m, heading {heading:.3f} rad, "
          f"steering {steer:.3f} rad.")
    return 0
