"""`preempt bench record-fps`: frame rate of the simulator window's real-time loop."""

from __future__ import annotations

import argparse


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``record-fps`` benchmark target."""
    parser = targets.add_parser(
        "record-fps",
        help="frame rate of `preempt record`'s window (needs the record extra; headless with "
        "SDL_VIDEODRIVER=dummy)",
    )
    parser.add_argument("--width", type=int, default=1280, help="window width [px] (default 1280)")
    parser.add_argument("--height", type=int, default=720, help="window height [px] (default 720)")
    parser.add_argument("--scenario", default="van-near-bi", help="scenario driven (default van-near-bi)")
    parser.add_argument("--seconds", type=float, default=8.0, help="longest wall time of the loop [s]")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from benchmarks import format_record_fps, time_record_fps

    print(format_record_fps(time_record_fps(args.width, args.height, args.scenario, args.seconds)))
    return 0
