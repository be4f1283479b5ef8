"""`preempt record`: people drive the study in a simulator window; their runs are recorded.

Modes (one per call):

* record a session: ``--out DIR --participant ID [--years Y --hours-per-week H] [--input ...]``
  (``--resume`` continues an interrupted one);
* ``--replay DIR``: play recorded runs back in the same view;
* ``--screenshot PNG`` (without ``--out``): drive one scenario until ``--screenshot-at`` and save
  the view (with ``--replay``: save the replayed view);
* ``--calibrate``: map a wheel's or gamepad's axes interactively and save ``--calibration``;
* ``--merge DIR DIR ... --out OUT``: merge recorded and simulated datasets into one folder.
"""

from __future__ import annotations

import argparse
import sys

_INPUTS = "keyboard|gamepad|wheel|script:FILE.csv|script:simulated"


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``record`` subcommand."""
    parser = sub.add_parser(
        "record",
        help="drive the study in a simulator window (wheel, gamepad or keyboard) and record the runs",
        description="A first-person driving-simulator window (pygame-ce, the `record` extra) in which a "
        "participant drives an unrecorded pilot run and the 8 study scenarios in a seeded random order; "
        "the runs are written to --out in the demonstration schema, so `preempt analyze` and `preempt "
        "train` read the folder unchanged. Keys: arrows/WASD drive, P pauses, Esc ends the session "
        "(the run in progress is discarded; --resume continues later).",
    )
    parser.add_argument("--out", default=None, help="dataset folder to record into (or the merged folder)")
    parser.add_argument("--participant", default=None, help="participant id, e.g. P07")
    parser.add_argument("--years", type=float, default=None, help="driving experience [years since licence]")
    parser.add_argument("--hours-per-week", type=float, default=None, help="driving per week [h]")
    parser.add_argument("--input", default="keyboard", metavar="SOURCE", help=f"{_INPUTS} (default keyboard)")
    parser.add_argument("--device", type=int, default=0, help="joystick index for gamepad/wheel (default 0)")
    parser.add_argument("--calibration", default=None, metavar="FILE", help="axis calibration TOML/JSON")
    parser.add_argument(
        "--calibrate", action="store_true", help="map the device's axes and save --calibration"
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue the participant's interrupted session"
    )
    parser.add_argument("--seed", type=int, default=0, help="session seed (run order and every run)")
    parser.add_argument(
        "--scenarios", default=None, metavar="A,B", help="drive only these study scenarios (default all 8)"
    )
    parser.add_argument("--no-pilot", action="store_true", help="skip the unrecorded pilot run")
    parser.add_argument("--replay", default=None, metavar="DIR", help="play the runs of a dataset back")
    parser.add_argument("--runs", default=None, metavar="IDS", help="with --replay: run ids, e.g. 0,3,5")
    parser.add_argument("--speed", type=float, default=1.0, help="with --replay: playback speed (default 1)")
    parser.add_argument(
        "--screenshot",
        default=None,
        metavar="PNG",
        help="without --out: save the view of --scenario at --screenshot-at as PNG and exit; with --out or "
        "--replay: F12 saves the current view there",
    )
    parser.add_argument(
        "--screenshot-at", type=float, default=0.0, metavar="S", help="run time of the picture [s]"
    )
    parser.add_argument(
        "--scenario",
        default="van-near-uni",
        help="with --screenshot: the scenario driven (default van-near-uni)",
    )
    parser.add_argument(
        "--merge", nargs="+", default=None, metavar="DIR", help="datasets to merge into --out"
    )
    parser.add_argument("--overwrite", action="store_true", help="with --merge: replace --out")
    parser.add_argument("--width", type=int, default=1280, help="window width [px] (default 1280)")
    parser.add_argument("--height", type=int, default=720, help="window height [px] (default 720)")
    parser.add_argument(
        "--fast",
        action="store_true",
        help="do not pace by the clock (scripted inputs only): one frame per 0.1 s step",
    )
    parser.set_defaults(handler=_run)


def _source(args: argparse.Namespace):
    from preempt_base import InvalidInputError
    from study.recorder import (
        JoystickSource,
        KeyboardSource,
        ScriptedSource,
        SimulatedDriverSource,
        default_calibration,
        load_calibration,
        require_pygame,
    )

    spec = args.input
    if spec == "keyboard":
        return KeyboardSource()
    if spec in ("gamepad", "wheel"):
        pygame = require_pygame()
        pygame.joystick.init()
        calibration = load_calibration(args.calibration) if args.calibration else default_calibration(spec)
        device = None
        if pygame.joystick.get_count() > args.device:
            device = pygame.joystick.Joystick(args.device)
        else:
            print(
                f"no joystick at index {args.device}; the window waits until one is plugged in",
                file=sys.stderr,
            )
        return JoystickSource(device, calibration)
    if spec == "script:simulated":
        return SimulatedDriverSource(seed=args.seed)
    if spec.startswith("script:"):
        return ScriptedSource(spec.removeprefix("script:"))
    raise InvalidInputError(f"--input must be one of {_INPUTS}, got {spec!r}")


def _ids(text: str) -> list[int]:
    from preempt_base import InvalidInputError

    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InvalidInputError(f"--runs must be comma-separated integers, got {text!r}") from None


def _form(args: argparse.Namespace):
    from preempt_base import InvalidInputError
    from study.recorder import ParticipantForm

    years, hours = args.years, args.hours_per_week
    if args.resume and years is None and hours is None:
        return None
    if (years is None or hours is None) and sys.stdin.isatty():
        print(f"Participant {args.participant}: a short form about driving experience.")
        try:
            if years is None:
                years = float(input("  years since your driving licence: "))
            if hours is None:
                hours = float(input("  hours you drive in a typical week: "))
        except ValueError as error:
            raise InvalidInputError(f"the form needs numbers: {error}") from None
    if years is None or hours is None:
        raise InvalidInputError("a new participant needs --years and --hours-per-week (the experience form)")
    return ParticipantForm(args.participant, years, hours)


def _run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from preempt_base import InvalidInputError
    from scenarios import STUDY_SCENARIO_NAMES
    from study import StudyProtocol

    if args.merge is not None:
        from study.recorder import merge_demonstrations

        if args.out is None:
            raise InvalidInputError("--merge needs --out (the merged dataset folder)")
        path = merge_demonstrations(args.merge, args.out, overwrite=args.overwrite)
        from study import load_demonstrations

        data = load_demonstrations(path)
        print(f"merged {len(data.runs)} runs of {len(data.driver_ids())} drivers into {path}")
        return 0

    from study.recorder import (
        Screenshot,
        SessionSettings,
        SimulatorWindow,
        ViewSettings,
        WindowSettings,
        calibrate_joystick,
        replay,
        run_session,
        save_calibration,
        screenshot_run,
    )

    scripted = args.input.startswith("script:")
    names = (
        STUDY_SCENARIO_NAMES
        if args.scenarios is None
        else tuple(n.strip() for n in args.scenarios.split(","))
    )
    settings = SessionSettings(
        protocol=StudyProtocol(scenario_names=names), seed=args.seed, pilot=not args.no_pilot
    )
    window_settings = WindowSettings(
        ViewSettings(args.width, args.height),
        realtime=not args.fast,
        interactive=not scripted and not (args.screenshot is not None and args.out is None),
    )
    if args.calibrate:
        if args.input not in ("wheel", "gamepad"):
            raise InvalidInputError(
                "--calibrate maps a joystick; use it with --input wheel or --input gamepad"
            )
        if args.calibration is None:
            raise InvalidInputError("--calibrate needs --calibration FILE (where to save the mapping)")
        from study.recorder import require_pygame

        pygame = require_pygame()
        with SimulatorWindow(window_settings, title="preempt record: calibration") as window:
            if pygame.joystick.get_count() <= args.device:
                raise InvalidInputError(f"no joystick at index {args.device}; plug the device in and retry")
            device = pygame.joystick.Joystick(args.device)
            calibration = calibrate_joystick(device, window.confirm, args.input)
        path = save_calibration(calibration, args.calibration)
        print(f"calibration of {calibration.device!r} saved to {path}")
        return 0

    if args.replay is not None:
        with SimulatorWindow(
            window_settings, title="preempt record: replay", screenshot_path=args.screenshot
        ) as window:
            shot = None if args.screenshot is None else Screenshot(Path(args.screenshot), args.screenshot_at)
            frames = replay(
                window, args.replay, None if args.runs is None else _ids(args.runs), args.speed, shot
            )
        print(f"replayed {frames} frames" + (f"; screenshot {args.screenshot}" if shot else ""))
        return 0

    if args.fast and not scripted:
        raise InvalidInputError(
            "--fast drives without the clock; only scripted inputs (script:...) may use it"
        )
    source = _source(args)
    if args.screenshot is not None and args.out is None:
        with SimulatorWindow(window_settings) as window:
            path = screenshot_run(
                window, source, args.scenario, args.screenshot, args.screenshot_at, settings, args.seed
            )
        print(f"screenshot of {args.scenario} at {args.screenshot_at:g} s saved to {path}")
        return 0

    if args.out is None or args.participant is None:
        raise InvalidInputError("recording needs --out DIR and --participant ID")
    picture = None if args.screenshot is None else Path(args.screenshot).resolve()
    if picture is not None and picture.is_relative_to(Path(args.out).resolve()):
        # The session replaces its folder whole after every run; a picture inside would go with it.
        raise InvalidInputError(f"--screenshot {args.screenshot} lies inside --out {args.out}; "
                                "save the view outside the dataset folder")
    form = _form(args)
    with SimulatorWindow(window_settings, screenshot_path=args.screenshot) as window:
        try:
            result = run_session(
                window,
                source,
                args.out,
                form,
                settings,
                participant=args.participant,
                resume=args.resume,
                log=print,
            )
        except KeyboardInterrupt:
            print("interrupted; the run in progress was discarded; continue with --resume", file=sys.stderr)
            return 130
    if result.status == "complete":
        print(
            f"session of {result.participant} complete: {len(result.recorded)} runs recorded in {result.path}"
        )
        return 0
    print(
        f"session of {result.participant} interrupted: {len(result.remaining)} runs remain; "
        f"continue with `preempt record --out {result.path} --participant {result.participant} --resume`"
    )
    return 1
