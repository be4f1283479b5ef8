"""`preempt envelope`: draw the learned envelope of a scenario (the paper's Figure 3)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `envelope` subcommand."""
    parser = sub.add_parser(
        "envelope", help="draw a scenario's learned envelope (hazard frame, ego frame, combined)",
        description="Draw the hazard-centric envelope of a scenario with its demonstrations behind "
                    "it and the same constraints in the ego frame; for several hazards also the "
                    "combined envelope over the road.")
    parser.add_argument("--models", default=None,
                        help="model file from `preempt train` (default: the shipped models)")
    parser.add_argument("--scenario", required=True, metavar="NAME|FILE",
                        help="study scenario name (e.g. van-near-uni) or a scenario .toml/.json file")
    parser.add_argument("--data", default=None, metavar="DIR",
                        help="demonstration directory whose runs of this scenario are drawn behind")
    parser.add_argument("--k-sigma", type=float, default=1.0, help="spread in standard deviations")
    parser.add_argument("--out", required=True, help="image file to write (.png, .pdf, .svg)")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:

    from constraints import ScenarioModelSet, default_models, plot_envelope_figure
    from scenarios import resolve_scenario

    models = ScenarioModelSet.load(args.models) if args.models else default_models()
    spec = resolve_scenario(args.scenario)
    runs = []
    if args.data:
        from scenarios import load_demonstrations

        dataset = load_demonstrations(args.data)
        runs = [r for r in dataset.good_runs() if r.scenario == spec.name]
    path = plot_envelope_figure(models, spec, args.out, runs, k_sigma=args.k_sigma)
    print(f"wrote {path}")
    return 0
