"""`preempt envelope`: draw the learned envelope of a scenario (the paper's Figure 3)."""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, add_overwrite, as_flag


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `envelope` subcommand."""
    parser = sub.add_parser(
        "envelope", help="draw a scenario's learned envelope (hazard frame, ego frame, combined)",
        description="Draw the hazard-centric envelope of a scenario with its demonstrations behind "
                    "it and the same constraints in the ego frame; for several hazards also the "
                    "combined envelope over the road. --scenario takes the same names and files "
                    "as `preempt drive`.")
    parser.add_argument("--models", default=None,
                        help="model file from `preempt train` (default: the shipped models)")
    parser.add_argument("--scenario", required=True, metavar="SCENARIO",
                        help="study name (e.g. van-near-uni), family[:variation] (e.g. three-hazards, "
                             "random:7, network:3) or a scenario .toml/.json file")
    parser.add_argument("--data", default=None, metavar="DIR",
                        help="demonstration directory whose runs of this scenario are drawn behind")
    parser.add_argument("--k-sigma", type=float, default=1.0, help="spread in standard deviations")
    parser.add_argument("--out", required=True, help="image file to write (.png, .pdf, .svg)")
    add_overwrite(parser)
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from preempt_base.atomic import check_output

    console = Console(args)
    out = check_output(args.out, overwrite=args.overwrite, kind="file")
    from constraints import GeneratorSettings, ScenarioModelSet, default_models, plot_envelope_figure
    from scenarios import resolve_scenario

    with as_flag("--k-sigma"):
        GeneratorSettings(k_sigma=args.k_sigma)
    models = ScenarioModelSet.load(args.models) if args.models else default_models()
    spec = resolve_scenario(args.scenario)
    runs = []
    if args.data:
        from study import load_demonstrations

        dataset = load_demonstrations(args.data)
        runs = [r for r in dataset.good_runs() if r.scenario == spec.name]
    path = plot_envelope_figure(models, spec, out, runs, k_sigma=args.k_sigma)
    console.say(f"wrote {path}")
    console.summary({"command": "envelope", "scenario": spec.name, "path": str(path),
                     "demonstrations_drawn": len(runs)})
    return 0
