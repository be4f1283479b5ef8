"""`preempt train DATA_DIR --out models.json`: learn one scenario model per scenario of a study.

Training is deterministic (key-frames, DTW barycentres, no random draws), so it takes no
``--seed``: the same data and settings give the same model file.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from preempt_cli._common import Console, add_json, add_overwrite, add_progress, as_flag

if TYPE_CHECKING:  # preempt_base loads NumPy: the command's help does not wait for it
    from preempt_base import JsonObject


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `train` subcommand."""
    parser = sub.add_parser(
        "train", help="learn scenario models (key-frames, DTW clusters) from demonstrations",
        description="Train one scenario model per scenario of a demonstration directory written by "
                    "`preempt study` (or converted recordings) and save them as one JSON model file. "
                    "Training draws no random numbers: the same data give the same file.")
    parser.add_argument("data_dir", metavar="DATA_DIR", help="directory of demonstrations")
    parser.add_argument("--out", required=True, help="model file to write (JSON)")
    parser.add_argument("--lateral-tolerance", type=float, default=0.05, metavar="M",
                        help="key-frame lateral tolerance [m]")
    parser.add_argument("--speed-tolerance", type=float, default=0.15, metavar="MPS",
                        help="key-frame speed tolerance [m/s]")
    add_overwrite(parser)
    add_progress(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


def dataset_provenance(directory: str, manifest: dict) -> JsonObject:
    """What a model file records about its training data.

    The folder's name (not the machine's path, which says nothing on another computer and leaks the user's
    layout), the source, and
    the checksums of the data files, which identify the data wherever they are copied.
    """
    from pathlib import Path

    listed = manifest.get("files")
    files: dict = listed if isinstance(listed, dict) else {}
    return {"name": Path(directory).resolve().name, "source": manifest.get("source"),
            "sha256": {name: entry.get("sha256") for name, entry in files.items() if isinstance(entry, dict)}}


def _run(args: argparse.Namespace) -> int:
    import time
    from dataclasses import replace

    from preempt_base.atomic import check_output

    console = Console(args)
    out = check_output(args.out, overwrite=args.overwrite, kind="file")
    from constraints import KeyframeSettings, TrainingSettings, train_models
    from study import load_demonstrations

    with as_flag("--lateral-tolerance"):
        keyframes = replace(KeyframeSettings(), lateral_tolerance_m=args.lateral_tolerance)
    with as_flag("--speed-tolerance"):
        keyframes = replace(keyframes, speed_tolerance_mps=args.speed_tolerance)
    settings = TrainingSettings(keyframes=keyframes)
    started = time.perf_counter()
    with console.bar(3, "train") as bar:
        bar.set_postfix_str("loading")
        dataset = load_demonstrations(args.data_dir)
        bar.update(1)
        bar.set_postfix_str(f"training on {len(dataset.runs)} runs")
        models = train_models(dataset, settings)
        bar.update(1)
        models = type(models)(models.models, {**models.metadata,
                                              "dataset": dataset_provenance(args.data_dir, dataset.manifest)})
        bar.set_postfix_str("writing")
        path = models.save(out)
        bar.update(1)
    elapsed = time.perf_counter() - started
    console.say(f"trained {len(models)} scenario models in {elapsed:.2f} s -> {path}")
    for model in models:
        console.say(f"  {model.name:<16} {model.n_demonstrations:4d} demonstrations  "
                    f"{model.keyframe_y_m.size:3d} key-frames  D_thresh {model.d_thresh_m:6.2f} m")
    console.summary({"command": "train", "path": str(path), "seconds": elapsed,
                     "models": [{"name": m.name, "demonstrations": m.n_demonstrations,
                                 "keyframes": int(m.keyframe_y_m.size), "d_thresh_m": m.d_thresh_m}
                                for m in models]})
    return 0
