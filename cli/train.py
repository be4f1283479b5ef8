"""`preempt train DATA_DIR --out models.json`: learn one scenario model per scenario of a study."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `train` subcommand."""
    parser = sub.add_parser(
        "train", help="learn scenario models (key-frames, DTW clusters) from demonstrations",
        description="Train one scenario model per scenario of a demonstration directory written by "
                    "`preempt study` (or converted recordings) and save them as one JSON model file.")
    parser.add_argument("data_dir", metavar="DATA_DIR", help="directory of demonstrations")
    parser.add_argument("--out", required=True, help="model file to write (JSON)")
    parser.add_argument("--lateral-tolerance", type=float, default=None, metavar="M",
                        help="key-frame lateral tolerance [m] (default 0.05)")
    parser.add_argument("--speed-tolerance", type=float, default=None, metavar="MPS",
                        help="key-frame speed tolerance [m/s] (default 0.15)")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    import time
    from dataclasses import replace

    from constraints import KeyframeSettings, TrainingSettings, train_models
    from scenarios import load_demonstrations

    keyframes = KeyframeSettings()
    if args.lateral_tolerance is not None:
        keyframes = replace(keyframes, lateral_tolerance_m=args.lateral_tolerance)
    if args.speed_tolerance is not None:
        keyframes = replace(keyframes, speed_tolerance_mps=args.speed_tolerance)
    settings = TrainingSettings(keyframes=keyframes)
    started = time.perf_counter()
    dataset = load_demonstrations(args.data_dir)
    models = train_models(dataset, settings)
    models = type(models)(models.models, {**models.metadata, "data_dir": str(args.data_dir)})
    path = models.save(args.out)
    print(f"trained {len(models)} scenario models in {time.perf_counter() - started:.2f} s -> {path}")
    for model in models:
        print(f"  {model.name:<16} {model.n_demonstrations:4d} demonstrations  "
              f"{model.keyframe_y_m.size:3d} key-frames  D_thresh {model.d_thresh_m:6.2f} m")
    return 0
