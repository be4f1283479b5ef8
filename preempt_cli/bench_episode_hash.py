"""`preempt bench episode-hash`: a fingerprint of the study's closed-loop episodes."""

from __future__ import annotations

import argparse

from preempt_cli._common import Console, add_json, comma_list, positive_int


def register(targets: argparse._SubParsersAction) -> None:
    """Add the ``episode-hash`` benchmark target."""
    parser = targets.add_parser(
        "episode-hash", help="hash of the study's closed-loop episodes (did a change keep behaviour?)",
        description="Drive the 8 study scenes with each policy and seed and print one SHA-256 over "
                    "every episode's states, inputs, envelope bounds and outcome (rounded to 1e-9), "
                    "with the outcomes. Run it on the code before and after a change.")
    parser.add_argument("--policies", type=comma_list(), default="lane-keeping,rule,learned",
                        help="comma-separated policies")
    parser.add_argument("--seeds", type=positive_int, default=3, help="seeds 0..N-1 per scene")
    add_json(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from benchmarks.episode_hash import format_episode_hash, study_episode_hash

    result = study_episode_hash(args.policies, range(args.seeds))
    Console(args).table(format_episode_hash(result), "bench episode-hash", result)
    return 0
